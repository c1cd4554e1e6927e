#pragma once
// The result of parsing one line, shared by every format parser: a value or a
// fault that says why (ParseError), where (1-based field number, 0 = the line
// as a whole) and which field by name. Parsers never throw on bad input and
// accept arbitrary bytes (fuzzer entry points call them directly).
#include <optional>
#include <string_view>

#include "navcal/drivers/formats/nmea.hpp"

namespace navcal::drivers::formats {

struct LineFault {
  ParseError error = ParseError::None;
  int field = 0;                 ///< 1-based data field (after the sentence id / header); 0: the line
  std::string_view field_name;   ///< static text naming the field ("latitude"); empty for the line
  explicit operator bool() const { return error != ParseError::None; }
};

template <class T>
struct Parsed {
  std::optional<T> value;
  LineFault fault;
  explicit operator bool() const { return value.has_value(); }
  /// The value; only when operator bool() is true.
  const T& operator*() const { return *value; }
  T& operator*() { return *value; }
  const T* operator->() const { return &*value; }
  T* operator->() { return &*value; }
};

/// A fault for field `field` (1-based) named `name`.
inline LineFault fault_at(ParseError e, int field, std::string_view name) { return {e, field, name}; }

}  // namespace navcal::drivers::formats
