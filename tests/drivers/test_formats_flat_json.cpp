// The one-level JSON reader of the GSIM/1 hot path: what it reads it reads as
// the full reader does, bit for bit; what it cannot read it declines.
#include <gtest/gtest.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <string_view>

#include "navcal/drivers/formats/flat_json.hpp"
#include "navcal/drivers/formats/json_text.hpp"

using navcal::drivers::formats::FlatJsonObject;
using navcal::drivers::formats::FlatJsonValue;
using navcal::drivers::formats::read_flat_json_object;
using navcal::drivers::formats::try_parse_json_text;

namespace {

/// Every member as the full reader has it: same keys, types and values.
void expect_same_as_full_reader(const std::string& text) {
  SCOPED_TRACE(text);
  const auto flat = read_flat_json_object(text);
  ASSERT_TRUE(flat.has_value());
  const auto full = try_parse_json_text(text);
  ASSERT_TRUE(full && full->is_object());
  ASSERT_EQ(flat->size(), full->size());
  for (const auto& [k, v] : full->items()) {
    const FlatJsonValue* f = flat->find(k);
    ASSERT_NE(f, nullptr) << k;
    switch (f->type) {
      case FlatJsonValue::Type::Null: EXPECT_TRUE(v.is_null()) << k; break;
      case FlatJsonValue::Type::Bool: EXPECT_EQ(v, f->boolean) << k; break;
      case FlatJsonValue::Type::Integer:
        ASSERT_TRUE(v.is_number_integer()) << k;
        EXPECT_EQ(v.get<std::int64_t>(), f->integer) << k;
        break;
      case FlatJsonValue::Type::Number:
        ASSERT_TRUE(v.is_number_float()) << k;
        EXPECT_EQ(std::bit_cast<std::uint64_t>(v.get<double>()), std::bit_cast<std::uint64_t>(f->number)) << k;
        break;
      case FlatJsonValue::Type::String: EXPECT_EQ(v.get<std::string>(), f->string) << k; break;
    }
    if (v.is_number()) EXPECT_EQ(std::bit_cast<std::uint64_t>(v.get<double>()), std::bit_cast<std::uint64_t>(f->as_double())) << k;
  }
}

}  // namespace

TEST(FlatJson, ReadsAGsimTruthLineAsTheFullReaderDoes) {
  expect_same_as_full_reader(
      R"({"event":"truth","t_ns":1397188040650000000,"lat_rad":0.6981317007977318,"lon_rad":2.0943951023931953,)"
      R"("height_m":52.25,"ve_mps":-3.1e-05,"vn_mps":10,"vu_mps":0,"heading_rad":-0.0,"pitch_rad":1E-3,"roll_rad":null})");
  expect_same_as_full_reader(" \t{ \"a\" : true ,\"b\":false,\"c\":\"x y\", \"d\":-0 , \"e\":0.5e+2}\r\n");
  expect_same_as_full_reader("{}");
  expect_same_as_full_reader(R"({"max":9223372036854775807,"min":-9223372036854775808,"tiny":4.9e-324})");
  const auto o = read_flat_json_object(R"({"event":"gnss","satellites":12,"pdop":1.5})");
  ASSERT_TRUE(o);
  EXPECT_EQ(o->find("event")->string, "gnss");
  EXPECT_EQ(o->find("satellites")->type, FlatJsonValue::Type::Integer);
  EXPECT_EQ(o->find("satellites")->as_double(), 12.0);
  EXPECT_EQ(o->find("absent"), nullptr);
}

// Outside the subset the reader declines, JSON or not: the caller's full
// parser then reads or refuses the line.
TEST(FlatJson, DeclinesWhatItDoesNotReadExactly) {
  for (const char* text : {
           R"({"a":{"b":1}})",                  // nested object
           R"({"a":[1,2]})",                    // array
           R"({"a":"\u00e9"})",                 // escape
           "{\"a\":\"\xc3\xa9\"}",              // UTF-8 (the full reader validates it)
           R"({"a\"b":1})",                     // escaped key
           R"({"a":1,"a":2})",                  // a key twice
           R"({"a":9223372036854775808})",      // beyond int64
           R"({"a":1e400})",                    // beyond a double
           R"([1])", R"("a")", "1", "",         // not an object
           R"({"a":01})", R"({"a":1.})", R"({"a":.5})", R"({"a":+1})", R"({"a":1e})", R"({"a":-})",
           R"({"a":tru})", R"({"a":truex})", R"({"a":nul})", R"({"a":NaN})", R"({"a":Infinity})",
           R"({"a":1,})", R"({,"a":1})", R"({"a" 1})", R"({"a":1)", R"({"a":1}})", R"({"a":1} x)",
           "{\"a\":\"tab\there\"}",            // a control character in a string
       }) {
    EXPECT_FALSE(read_flat_json_object(text).has_value()) << text;
  }
  std::string many = "{";
  for (std::size_t i = 0; i <= FlatJsonObject::kMaxMembers; ++i) many += (i ? ",\"k" : "\"k") + std::to_string(i) + "\":1";
  many += "}";
  EXPECT_FALSE(read_flat_json_object(many)) << "more members than it holds";
  ASSERT_TRUE(try_parse_json_text(many)) << "which the full reader reads";
}

// Random doubles in every form a simulator may print them (shortest, %.17g,
// %.6e, fixed), random spacing and key order: bit-identical to the full reader.
TEST(FlatJson, RandomLinesAgreeWithTheFullReaderBitForBit) {
  std::mt19937_64 rng(20261221);
  std::uniform_int_distribution<std::uint64_t> bits;
  std::uniform_int_distribution<int> form(0, 4), space(0, 3);
  const auto ws = [&] { return std::string(static_cast<std::size_t>(space(rng) == 0 ? 1 : 0), ' '); };
  int read = 0;
  for (int n = 0; n < 20000; ++n) {
    std::string line = "{" + ws();
    bool may_decline = false;
    for (int k = 0; k < 10; ++k) {
      double v = std::bit_cast<double>(bits(rng));
      if (!std::isfinite(v)) v = 0.25;
      char buf[64];
      switch (form(rng)) {
        case 0: *std::to_chars(buf, buf + sizeof buf, v).ptr = '\0'; break;
        case 1: std::snprintf(buf, sizeof buf, "%.17g", v); break;
        case 2: std::snprintf(buf, sizeof buf, "%.6e", v); break;
        case 3: std::snprintf(buf, sizeof buf, "%.9f", std::fmod(v, 1e6)); break;
        default: std::snprintf(buf, sizeof buf, "%lld", static_cast<long long>(bits(rng) >> 2)); break;
      }
      // Declined with reason: an integer token beyond int64 (a large double
      // printed without exponent), or a subnormal (from_chars' range error).
      const std::string_view tok(buf);
      if (tok.find_first_of(".eE") == std::string_view::npos && std::abs(v) >= 9.2e18) may_decline = true;
      if (v != 0 && std::abs(v) < 2.2250738585072014e-308) may_decline = true;
      if (k) line += "," + ws();
      line += "\"k" + std::to_string(k) + "\"" + ws() + ":" + ws() + buf + ws();
    }
    line += "}";
    const auto flat = read_flat_json_object(line);
    if (!flat) {
      EXPECT_TRUE(may_decline) << line;
      continue;
    }
    ++read;
    expect_same_as_full_reader(line);
    if (HasFailure()) return;
  }
  EXPECT_GT(read, 18000) << "most lines are inside the subset";
}
