#pragma once
// Seeded random numbers for the synthetic sensors: the same stream on every
// compiler and standard library, and fast enough for tens of millions of normal
// deviates per second.
//
//  - Xoshiro256pp: the xoshiro256++ generator of Blackman & Vigna ("Scrambled
//    linear pseudorandom number generators", ACM TOMS 47(4), 2021), a 256-bit
//    state seeded from one 64-bit seed through SplitMix64 (as the authors
//    recommend). Meets UniformRandomBitGenerator.
//  - NormalStream: standard normal deviates by the ziggurat method (Marsaglia &
//    Tsang 2000, "The Ziggurat Method for Generating Random Variables", J. Stat.
//    Softw. 5(8)), 128 layers of equal area, two deviates per 64-bit output (32
//    bits each: 7 layer bits, 1 sign bit, 24 bits of uniform: the deviates sit on
//    a grid of ≤ 2.3e-7, far finer than any sensor's quantisation). Made a block
//    at a time: the ≈ 98.8 % that fall inside a layer's rectangle without a branch,
//    the rest (wedges and the tail) afterwards in order, so the stream depends only
//    on the seed.
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace navcal::core {

/// SplitMix64's output function (Steele, Lea & Flood 2014): a bijective mix of
/// 64 bits, so nearby inputs (a seed and a time, a seed + 1) give unrelated outputs.
constexpr std::uint64_t splitmix64_mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

class Xoshiro256pp {
 public:
  using result_type = std::uint64_t;
  explicit Xoshiro256pp(std::uint64_t seed = 0);
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }
  result_type operator()() {
    const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

class NormalStream {
 public:
  explicit NormalStream(std::uint64_t seed) : engine_(seed) {}
  /// The next standard normal deviate.
  double operator()() {
    if (next_ == kBlock) refill();
    return block_[next_++];
  }
  Xoshiro256pp& engine() { return engine_; }

 private:
  static constexpr std::size_t kBlock = 256;
  void refill();
  Xoshiro256pp engine_;
  std::array<double, kBlock> block_{};
  std::size_t next_ = kBlock;
};

}  // namespace navcal::core
