#include <gtest/gtest.h>

#include <limits>

#include "navcal/drivers/caltt3.hpp"

using namespace navcal::drivers::caltt3;

// Guards the float conversion against libmodbus 3.1.6's modbus_get_float_abcd
// byte-order bug: 123456.0f is 0x47F12000, so ABCD puts 0x47F1 first.
TEST(Caltt3Float, KnownVectorAbcd) {
  std::uint16_t r[2];
  encode_f32(123456.0f, WordOrder::ABCD, r);
  EXPECT_EQ(r[0], 0x47F1);
  EXPECT_EQ(r[1], 0x2000);
  const std::uint16_t in[2] = {0x47F1, 0x2000};
  EXPECT_EQ(decode_f32(in, WordOrder::ABCD), 123456.0f);
}

TEST(Caltt3Float, OtherWordOrders) {
  std::uint16_t r[2];
  encode_f32(123456.0f, WordOrder::CDAB, r);
  EXPECT_EQ(r[0], 0x2000); EXPECT_EQ(r[1], 0x47F1);
  encode_f32(123456.0f, WordOrder::BADC, r);
  EXPECT_EQ(r[0], 0xF147); EXPECT_EQ(r[1], 0x0020);
  encode_f32(123456.0f, WordOrder::DCBA, r);
  EXPECT_EQ(r[0], 0x0020); EXPECT_EQ(r[1], 0xF147);
}

TEST(Caltt3Float, RoundTripEveryOrder) {
  const float values[] = {0.0f, -0.0f, 1.0f, -273.15f, 359.99999f, 400.0f, 1e-7f,
                          std::numeric_limits<float>::max(), std::numeric_limits<float>::denorm_min()};
  for (auto o : {WordOrder::ABCD, WordOrder::CDAB, WordOrder::BADC, WordOrder::DCBA}) {
    for (float v : values) {
      std::uint16_t r[2];
      encode_f32(v, o, r);
      EXPECT_EQ(std::bit_cast<std::uint32_t>(decode_f32(r, o)), std::bit_cast<std::uint32_t>(v));
    }
  }
}

TEST(Caltt3Int, SignedAndUnsigned) {
  std::uint16_t r[2];
  encode_i32(-1, WordOrder::ABCD, r);
  EXPECT_EQ(r[0], 0xFFFF); EXPECT_EQ(r[1], 0xFFFF);
  encode_i32(359'999'999, WordOrder::ABCD, r);  // µ° just below a full turn
  EXPECT_EQ(decode_i32(r, WordOrder::ABCD), 359'999'999);
  encode_i32(-123'456'789, WordOrder::CDAB, r);
  EXPECT_EQ(decode_i32(r, WordOrder::CDAB), -123'456'789);
  encode_u32(0xDEADBEEF, WordOrder::ABCD, r);
  EXPECT_EQ(r[0], 0xDEAD); EXPECT_EQ(r[1], 0xBEEF);
  EXPECT_EQ(decode_u32(r, WordOrder::ABCD), 0xDEADBEEFu);
}
