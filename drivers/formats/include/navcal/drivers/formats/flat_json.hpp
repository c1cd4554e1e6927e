#pragma once
// A JSON object of one level, read without building a tree: the fast path of a
// line protocol whose hot lines are such objects (the GSIM/1 truth and gnss
// events, thousands a second). It reads a subset exactly as parse_json_text
// reads it, and declines (nullopt) everything outside the subset, for the
// caller's full parser to read or refuse. The subset: an object whose keys and
// string values are printable ASCII without escapes, whose values are numbers
// (an integer within int64, or a finite double), strings, true, false or null;
// no key twice; at most kMaxMembers members; JSON whitespace around tokens.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace navcal::drivers::formats {

struct FlatJsonValue {
  enum class Type : std::uint8_t { Null, Bool, Integer, Number, String };
  Type type = Type::Null;
  bool boolean = false;
  std::int64_t integer = 0;  ///< Type::Integer: a number token without fraction or exponent
  double number = 0;         ///< Type::Number
  std::string_view string;   ///< Type::String, a view into the text read
  bool is_number() const { return type == Type::Integer || type == Type::Number; }
  /// A number as a double (an integer converted), as nlohmann's get<double>.
  double as_double() const { return type == Type::Integer ? static_cast<double>(integer) : number; }
};

class FlatJsonObject {
 public:
  static constexpr std::size_t kMaxMembers = 24;
  /// The member's value; nullptr when the object has no such key.
  const FlatJsonValue* find(std::string_view key) const;
  std::size_t size() const { return n_; }

 private:
  friend std::optional<FlatJsonObject> read_flat_json_object(std::string_view text) noexcept;
  std::array<std::string_view, kMaxMembers> keys_{};
  std::array<FlatJsonValue, kMaxMembers> values_{};
  std::size_t n_ = 0;
};

/// The object, with views into `text` (which must outlive it); nullopt for
/// text outside the subset, whether or not it is JSON.
std::optional<FlatJsonObject> read_flat_json_object(std::string_view text) noexcept;

}  // namespace navcal::drivers::formats
