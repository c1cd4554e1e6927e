#include "navcal/core/random.hpp"

#include <bit>
#include <cmath>

namespace navcal::core {

Xoshiro256pp::Xoshiro256pp(std::uint64_t seed) {
  // SplitMix64 (Steele, Lea & Flood 2014) spreads the seed over the state; it never
  // yields an all-zero state.
  for (std::uint64_t& s : s_) {
    seed += 0x9E3779B97F4A7C15ull;
    s = splitmix64_mix(seed);
  }
}

namespace {

class Ziggurat {
 public:
  Ziggurat() {
    const auto f = [](double x) { return std::exp(-0.5 * x * x); };
    x_[0] = kV / f(kR);  // width of the base strip's rectangle-equivalent
    x_[1] = kR;
    for (int i = 1; i < 127; ++i) x_[i + 1] = std::sqrt(-2.0 * std::log(kV / x_[i] + f(x_[i])));
    x_[128] = 0.0;
    for (int i = 0; i <= 128; ++i) {
      f_[i] = f(x_[i]);
      w_[i] = x_[i] * 0x1.0p-24;
    }
  }

  /// |z| of 32 bits when it falls inside its layer's rectangle; `inside` says so.
  double fast(std::uint32_t bits, bool& inside) const {
    const std::uint32_t i = bits & 0x7Fu;
    const double z = static_cast<double>(bits >> 8) * w_[i];  // uniform in [0, x_i)
    inside = z < x_[i + 1];
    // The sign bit (bit 7) becomes the double's sign bit.
    return std::bit_cast<double>(std::bit_cast<std::uint64_t>(z) | (static_cast<std::uint64_t>(bits & 0x80u) << 56));
  }

  /// The full method for bits whose fast path was rejected (wedge or tail).
  double slow(std::uint32_t bits, Xoshiro256pp& rng) const {
    for (;;) {
      const int i = static_cast<int>(bits & 0x7Fu);
      const double z = static_cast<double>(bits >> 8) * w_[i];
      const double sign = (bits & 0x80u) ? -1.0 : 1.0;
      if (z < x_[i + 1]) return sign * z;
      if (i == 0) return sign * tail(rng);
      // Wedge of layer i between x_[i+1] and x_[i]: accept under the density.
      const double y = f_[i] + rng.uniform() * (f_[i + 1] - f_[i]);
      if (y < std::exp(-0.5 * z * z)) return sign * z;
      bits = static_cast<std::uint32_t>(rng() >> 32);
    }
  }

 private:
  static constexpr double kR = 3.442619855899;
  static constexpr double kV = 9.91256303526217e-3;

  // (0, 1]: safe under log.
  static double uniform_open0(Xoshiro256pp& rng) { return (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53; }

  // Marsaglia's tail method for |z| > r.
  static double tail(Xoshiro256pp& rng) {
    for (;;) {
      const double a = -std::log(uniform_open0(rng)) / kR;
      const double b = -std::log(uniform_open0(rng));
      if (2.0 * b > a * a) return kR + a;
    }
  }

  std::array<double, 129> x_{};
  std::array<double, 129> f_{};
  std::array<double, 129> w_{};
};

const Ziggurat& ziggurat() {
  static const Ziggurat z;
  return z;
}

}  // namespace

void NormalStream::refill() {
  const Ziggurat& z = ziggurat();
  // Pass 1: two deviates per engine output; the rejected ones are noted (index
  // and bits) without a branch. Pass 2: those, in order, by the full method.
  std::array<std::uint16_t, kBlock> reject_at;
  std::array<std::uint32_t, kBlock> reject_bits;
  std::size_t rejects = 0;
  for (std::size_t k = 0; k < kBlock; k += 2) {
    const std::uint64_t r = engine_();
    const auto lo = static_cast<std::uint32_t>(r), hi = static_cast<std::uint32_t>(r >> 32);
    bool in_lo, in_hi;
    block_[k] = z.fast(lo, in_lo);
    block_[k + 1] = z.fast(hi, in_hi);
    reject_at[rejects] = static_cast<std::uint16_t>(k);
    reject_bits[rejects] = lo;
    rejects += !in_lo;
    reject_at[rejects] = static_cast<std::uint16_t>(k + 1);
    reject_bits[rejects] = hi;
    rejects += !in_hi;
  }
  for (std::size_t j = 0; j < rejects; ++j) block_[reject_at[j]] = z.slow(reject_bits[j], engine_);
  next_ = 0;
}

}  // namespace navcal::core
