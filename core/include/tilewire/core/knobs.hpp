// Knobs (tilewire::core): every TW_* environment variable tilewire reads, in
// one table with its kind, range, default and one line of help
// (tilewire/core/detail/knob_table.hpp), and the one strict parser that
// reads them, this table's or a program's own (support/program_knobs.hpp).
// A bad value is a tw::Error naming the variable and what it accepts, never
// a silent fallback to the default.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "tilewire/core/detail/knob_table.hpp"
#include "tilewire/core/knob.hpp"

namespace tw::core {

// The library's default of knob `name`, at compile time: a reader takes
// its default from the table, so the table states it once. A name that is
// not in the table, or has no numeric default, does not compile.
consteval std::uint64_t knob_default(std::string_view name) {
  for (const Knob& k : detail::kLibraryKnobs)
    if (k.name == name && k.value != kNoDefault) return k.value;
  throw "knob_default: no such knob with a numeric default";  // not a constant: a compile error
}

// A knob's default as tw-info and the README show it: the number (bytes in
// KiB, MiB or GiB where exact), then the fallback's words.
std::string default_text(const Knob& k);

// The library's table, in the order tw-info prints it.
std::span<const Knob> knobs() noexcept;
// The entry of `name`; throws tw::Error for a name not in the table (a
// programming error: every knob must be listed).
const Knob& knob(std::string_view name);
// The entry of `name` in `table` (a program's own); throws tw::Error naming
// the table, `where`, for a name not in it.
const Knob& knob_in(std::span<const Knob> table, std::string_view name, std::string_view where);

// The value of a knob from the environment, or nullopt when it is unset or
// empty. Throws tw::Error naming the variable when the value is malformed or
// out of range.
std::optional<std::uint64_t> knob_count(std::string_view name);  // count, bytes
std::optional<double> knob_real(std::string_view name);          // real
std::optional<std::string> knob_text(std::string_view name);     // choice, text
// The same for an entry of any table (a program's own).
std::optional<std::uint64_t> read_count(const Knob& k);
std::optional<double> read_real(const Knob& k);
std::optional<std::string> read_text(const Knob& k);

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
std::vector<KnobState> knob_states();  // the library's table
std::vector<KnobState> knob_states(std::span<const Knob> table);
// TW_* variables set in the environment that no table entry names (a typo
// such as TW_SPINNS would otherwise be ignored without a word). TW_TEST_*
// and TW_BENCH_* are the test suites' and benchmarks' (their table is
// theirs), as are the soft-RoCE harness's and the fuzz runner's.
std::vector<std::string> unknown_knobs();
// Says once a process, on stderr, which TW_* variables no knob names (with
// the nearest name). The first read of any knob calls it; a program that
// reads none (tw-run) calls it itself.
void warn_unknown_knobs_once();
// Its line for one such variable.
std::string unknown_knob_warning(std::string_view name);

}  // namespace tw::core
