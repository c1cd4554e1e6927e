// The one-level JSON reader (read_flat_json_object) against the full reader.
// Input: a line. Invariant: whatever the one-level reader reads, the full
// reader reads too, as an object with the same members, types and values
// (doubles bit for bit); the one-level reader may decline anything.
#include <bit>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_common.hpp"
#include "navcal/drivers/formats/flat_json.hpp"
#include "navcal/drivers/formats/json_text.hpp"

using namespace navcal::drivers::formats;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto flat = read_flat_json_object(text);
  if (!flat) return 0;
  const auto full = try_parse_json_text(text);
  FUZZ_CHECK(full && full->is_object());
  FUZZ_CHECK(full->size() == flat->size());
  for (const auto& [k, v] : full->items()) {
    const FlatJsonValue* f = flat->find(k);
    FUZZ_CHECK(f != nullptr);
    switch (f->type) {
      case FlatJsonValue::Type::Null: FUZZ_CHECK(v.is_null()); break;
      case FlatJsonValue::Type::Bool: FUZZ_CHECK(v.is_boolean() && v.get<bool>() == f->boolean); break;
      case FlatJsonValue::Type::Integer: FUZZ_CHECK(v.is_number_integer() && v.get<std::int64_t>() == f->integer); break;
      case FlatJsonValue::Type::Number:
        FUZZ_CHECK(v.is_number_float() && std::bit_cast<std::uint64_t>(v.get<double>()) == std::bit_cast<std::uint64_t>(f->number));
        break;
      case FlatJsonValue::Type::String: FUZZ_CHECK(v.is_string() && v.get<std::string>() == f->string); break;
    }
  }
  return 0;
}
