// The bounded JSON reader every outside JSON goes through (bodies, WebSocket
// messages, device replies, config files).
#include <gtest/gtest.h>

#include <string>

#include "navcal/drivers/formats/json_text.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"

using navcal::drivers::formats::json_too_deep_at;
using navcal::drivers::formats::JsonTextError;
using navcal::drivers::formats::parse_json_text;
using navcal::drivers::formats::try_parse_json_text;

TEST(JsonText, DepthIsCountedOutsideStringsOnly) {
  EXPECT_FALSE(json_too_deep_at(R"({"a":[1,{"b":2}]})", 3));
  EXPECT_EQ(json_too_deep_at(R"({"a":[1,{"b":2}]})", 2), 8u) << "the third level opens at byte 8";
  EXPECT_FALSE(json_too_deep_at(R"({"a":"[[[[{{{{"})", 1)) << "brackets in a string are text";
  EXPECT_FALSE(json_too_deep_at(R"({"a":"\"[[[["})", 1)) << "an escaped quote does not end the string";
  EXPECT_EQ(json_too_deep_at(R"(["\\",[[]]])", 2), 7u) << "an escaped backslash does end it";
  EXPECT_FALSE(json_too_deep_at("[][][][]", 1)) << "siblings do not add up";
}

TEST(JsonText, DeepDocumentIsRefusedInLinearTime) {
  const std::size_t n = 1'000'000;
  const std::string deep = std::string(n, '[') + std::string(n, ']');
  try {
    (void)parse_json_text(deep);
    FAIL() << "a document nested a million deep was accepted";
  } catch (const JsonTextError& e) {
    EXPECT_EQ(e.byte, 64u);
    EXPECT_NE(std::string(e.what()).find("nested more than 64 levels deep at byte 64"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(try_parse_json_text(deep));
  // At the limit it is read.
  const std::string at_limit = std::string(64, '[') + std::string(64, ']');
  EXPECT_TRUE(parse_json_text(at_limit).is_array());
}

TEST(JsonText, EveryRefusalIsOneErrorType) {
  auto message = [](const std::string& text, navcal::drivers::formats::JsonTextLimits l = {}) {
    try {
      (void)parse_json_text(text, l);
    } catch (const JsonTextError& e) {
      return std::string(e.what());
    } catch (...) {
      return std::string("another exception type");
    }
    return std::string("accepted");
  };
  EXPECT_NE(message(R"({"n":1e400})").find("beyond the range of a double"), std::string::npos);
  EXPECT_NE(message(R"({"n":-1e400})").find("beyond the range of a double"), std::string::npos);
  EXPECT_NE(message(R"({"a":)").find("malformed JSON at byte"), std::string::npos);
  EXPECT_NE(message("").find("malformed JSON"), std::string::npos);
  EXPECT_NE(message(R"({"a":1})", {.max_depth = 64, .max_bytes = 3}).find("7 bytes, more than the 3"), std::string::npos);
  EXPECT_EQ(message(R"({"a":[1.5e300,"x"]})"), "accepted");
}

TEST(JsonText, ConfigFilesAreBounded) {
  // The scenario reader goes through it: a hostile S.json is a clear error, not a crash.
  const std::string deep = R"({"start":)" + std::string(100'000, '[') + std::string(100'000, ']') + "}";
  try {
    (void)navcal::drivers::formats::scenario_from_json(deep, "S.json");
    FAIL() << "accepted";
  } catch (const navcal::drivers::formats::ScenarioJsonError& e) {
    EXPECT_NE(std::string(e.what()).find("S.json: not valid JSON (the JSON is nested more than"), std::string::npos)
        << e.what();
  }
}
