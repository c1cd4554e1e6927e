#include "navcal/drivers/caltt3.hpp"

#include <bit>

namespace navcal::drivers::caltt3 {
namespace {

// Split a 32-bit value into bytes A (most significant) … D and place them in
// two 16-bit registers in the given order. Register 0 is sent first.
void put(std::uint32_t v, WordOrder o, std::uint16_t out[2]) {
  const std::uint16_t a = static_cast<std::uint16_t>((v >> 24) & 0xFF), b = static_cast<std::uint16_t>((v >> 16) & 0xFF);
  const std::uint16_t c = static_cast<std::uint16_t>((v >> 8) & 0xFF), d = static_cast<std::uint16_t>(v & 0xFF);
  switch (o) {
    case WordOrder::ABCD: out[0] = static_cast<std::uint16_t>(a << 8 | b); out[1] = static_cast<std::uint16_t>(c << 8 | d); break;
    case WordOrder::CDAB: out[0] = static_cast<std::uint16_t>(c << 8 | d); out[1] = static_cast<std::uint16_t>(a << 8 | b); break;
    case WordOrder::BADC: out[0] = static_cast<std::uint16_t>(b << 8 | a); out[1] = static_cast<std::uint16_t>(d << 8 | c); break;
    case WordOrder::DCBA: out[0] = static_cast<std::uint16_t>(d << 8 | c); out[1] = static_cast<std::uint16_t>(b << 8 | a); break;
  }
}

std::uint32_t get(const std::uint16_t in[2], WordOrder o) {
  const std::uint32_t r0 = in[0], r1 = in[1];
  const std::uint32_t hi0 = r0 >> 8, lo0 = r0 & 0xFF, hi1 = r1 >> 8, lo1 = r1 & 0xFF;
  std::uint32_t a = 0, b = 0, c = 0, d = 0;
  switch (o) {
    case WordOrder::ABCD: a = hi0; b = lo0; c = hi1; d = lo1; break;
    case WordOrder::CDAB: c = hi0; d = lo0; a = hi1; b = lo1; break;
    case WordOrder::BADC: b = hi0; a = lo0; d = hi1; c = lo1; break;
    case WordOrder::DCBA: d = hi0; c = lo0; b = hi1; a = lo1; break;
  }
  return a << 24 | b << 16 | c << 8 | d;
}

}  // namespace

void encode_f32(float v, WordOrder o, std::uint16_t out[2]) { put(std::bit_cast<std::uint32_t>(v), o, out); }
float decode_f32(const std::uint16_t in[2], WordOrder o) { return std::bit_cast<float>(get(in, o)); }
void encode_i32(std::int32_t v, WordOrder o, std::uint16_t out[2]) { put(static_cast<std::uint32_t>(v), o, out); }
std::int32_t decode_i32(const std::uint16_t in[2], WordOrder o) { return static_cast<std::int32_t>(get(in, o)); }
void encode_u32(std::uint32_t v, WordOrder o, std::uint16_t out[2]) { put(v, o, out); }
std::uint32_t decode_u32(const std::uint16_t in[2], WordOrder o) { return get(in, o); }

}  // namespace navcal::drivers::caltt3
