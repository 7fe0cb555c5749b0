// One entry of a knob table: a TW_* environment variable with its kind,
// range, default and help (tilewire/core/knobs.hpp reads them; the
// library's table is tilewire/core/detail/knob_table.hpp).
#pragma once

#include <cstdint>
#include <string_view>

namespace tw::core {

enum class KnobKind : std::uint8_t {
  count,   // a decimal integer in [min, max]
  bytes,   // a count of bytes; k, m or g (powers of 1024) may follow the digits
  real,    // a decimal number in [min, max]
  choice,  // one of `choices` ('|'-separated)
  text,    // free text, checked by its reader (a URI, host:port, a key)
};

// `value` of a knob whose default is not one number (it depends on the
// host, or the knob is text): `fallback` says what applies.
inline constexpr std::uint64_t kNoDefault = ~std::uint64_t{0};

struct Knob {
  std::string_view name;
  KnobKind kind;
  std::uint64_t min = 0;  // count, bytes, real: inclusive range
  std::uint64_t max = 0;
  std::uint64_t value = kNoDefault;  // count, bytes: the default, read by name (knob_default)
  std::string_view choices;          // choice only
  // What applies when unset besides `value` ("or 0 when oversubscribed"),
  // or instead of it, as a person reads it.
  std::string_view fallback;
  std::string_view reader;  // who reads it: a layer or a tool
  std::string_view help;    // one line: what it does and why one would set it
};

}  // namespace tw::core
