// Knobs (tilewire::core): every TW_* environment variable tilewire reads, in
// one table with its kind, range, default and one line of help, and the one
// strict parser that reads them. A bad value is a tw::Error naming the
// variable and what it accepts, never a silent fallback to the default.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tw::core {

enum class KnobKind : std::uint8_t {
  count,   // a decimal integer in [min, max]
  bytes,   // a count of bytes; k, m or g (powers of 1024) may follow the digits
  real,    // a decimal number in [min, max]
  choice,  // one of `choices` ('|'-separated)
  text,    // free text, checked by its reader (a URI, host:port, a key)
};

struct Knob {
  std::string_view name;
  KnobKind kind;
  std::uint64_t min = 0;  // count, bytes, real: inclusive range
  std::uint64_t max = 0;
  std::string_view choices;   // choice only
  std::string_view fallback;  // what applies when unset, as a person reads it
  std::string_view reader;    // who reads it: a layer or a tool
  std::string_view help;      // one line: what it does and why one would set it
};

// The whole table, in the order tw-info prints it.
std::span<const Knob> knobs() noexcept;
// The entry of `name`; throws tw::Error for a name not in the table (a
// programming error: every knob must be listed).
const Knob& knob(std::string_view name);

// The value of a knob from the environment, or nullopt when it is unset or
// empty. Throws tw::Error naming the variable when the value is malformed or
// out of range.
std::optional<std::uint64_t> knob_count(std::string_view name);  // count, bytes
std::optional<double> knob_real(std::string_view name);          // real
std::optional<std::string> knob_text(std::string_view name);     // choice, text

// The same, with the caller's default when unset (defaults that depend on the
// host, such as TW_SPIN_NS when oversubscribed, stay with their reader).
inline std::uint64_t knob_count_or(std::string_view name, std::uint64_t fallback) {
  return knob_count(name).value_or(fallback);
}
inline std::string knob_text_or(std::string_view name, std::string fallback) {
  auto v = knob_text(name);
  return v ? std::move(*v) : std::move(fallback);
}

// One knob as tw-info shows it: its current value and where it came from.
struct KnobState {
  const Knob* knob = nullptr;
  std::string value;   // the environment's text, or the default's
  std::string source;  // "environment", "default", or "INVALID: expected ..."
};
std::vector<KnobState> knob_states();
// TW_* variables set in the environment that no table entry names (a typo
// such as TW_SPINNS would otherwise be ignored without a word).
std::vector<std::string> unknown_knobs();
// Says once a process, on stderr, which TW_* variables no knob names (with
// the nearest name). The first read of any knob calls it; a program that
// reads none (tw-run) calls it itself.
void warn_unknown_knobs_once();
// Its line for one such variable.
std::string unknown_knob_warning(std::string_view name);

}  // namespace tw::core
