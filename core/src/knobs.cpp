// The knob tables' strict parser (the library's table is
// tilewire/core/detail/knob_table.hpp). Defaults are explained where they
// are used (one line each) and measured in docs/PERFORMANCE.md.
#include "tilewire/core/knobs.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include "tilewire/core/error.hpp"

extern char** environ;

namespace tw::core {
namespace {

using detail::kLibraryKnobs;

const char* raw(std::string_view name) {
  warn_unknown_knobs_once();
  const std::string n(name);
  const char* v = std::getenv(n.c_str());
  return v != nullptr && *v != '\0' ? v : nullptr;
}

[[noreturn]] void refuse(const Knob& k, const char* value, std::string_view expected) {
  throw Error(std::string(k.name) + "='" + value + "': expected " + std::string(expected) + " (" +
              std::string(k.help) + ")");
}

std::string range_text(const Knob& k, std::string_view what) {
  return std::string(what) + " in " + std::to_string(k.min) + ".." + std::to_string(k.max);
}

std::uint64_t parse_count(const Knob& k, const char* v) {
  const char* end = v + std::strlen(v);
  const std::string_view what =
      k.kind == KnobKind::bytes ? "a byte count (digits, then k, m or g)" : "a decimal count";
  std::uint64_t n = 0;
  auto [p, ec] = std::from_chars(v, end, n);
  if (ec != std::errc{} || p == v) refuse(k, v, range_text(k, what));
  if (k.kind == KnobKind::bytes && p != end && p + 1 == end) {
    int shift = 0;
    switch (*p) {
      case 'k':
      case 'K':
        shift = 10;
        break;
      case 'm':
      case 'M':
        shift = 20;
        break;
      case 'g':
      case 'G':
        shift = 30;
        break;
      default:
        refuse(k, v, range_text(k, what));
    }
    if (n > (UINT64_MAX >> shift)) refuse(k, v, range_text(k, what));
    n <<= shift;
    ++p;
  }
  if (p != end || n < k.min || n > k.max) refuse(k, v, range_text(k, what));
  return n;
}

bool is_choice(const Knob& k, std::string_view v) {
  std::string_view rest = k.choices;
  while (!rest.empty()) {
    const auto bar = rest.find('|');
    if (rest.substr(0, bar) == v) return true;
    if (bar == std::string_view::npos) break;
    rest.remove_prefix(bar + 1);
  }
  return false;
}

// Checks a value against its entry; returns what was expected, or "".
std::string check(const Knob& k, const char* v) {
  try {
    switch (k.kind) {
      case KnobKind::count:
      case KnobKind::bytes:
        parse_count(k, v);
        break;
      case KnobKind::real:
        (void)read_real(k);
        break;
      case KnobKind::choice:
      case KnobKind::text:
        (void)read_text(k);
        break;
    }
  } catch (const Error& e) {
    // The message is "NAME='value': expected ... (help)": keep the middle.
    std::string_view m(e.what());
    const auto from = m.find("expected");
    const auto to = m.rfind(" (");
    return std::string(
        m.substr(from, to == std::string_view::npos || to < from ? m.npos : to - from));
  }
  return {};
}

}  // namespace

std::span<const Knob> knobs() noexcept {
  return kLibraryKnobs;
}

const Knob& knob_in(std::span<const Knob> table, std::string_view name, std::string_view where) {
  for (const Knob& k : table)
    if (k.name == name) return k;
  throw Error("knob " + std::string(name) + " is not in " + std::string(where));
}

const Knob& knob(std::string_view name) {
  return knob_in(kLibraryKnobs, name,
                 "tilewire's knob table (tilewire/core/detail/knob_table.hpp)");
}

std::string default_text(const Knob& k) {
  std::string out;
  if (k.value != kNoDefault) {
    const std::uint64_t v = k.value;
    if (k.kind == KnobKind::bytes && v >= (1ULL << 30) && v % (1ULL << 30) == 0)
      out = std::to_string(v >> 30) + " GiB";
    else if (k.kind == KnobKind::bytes && v >= (1ULL << 20) && v % (1ULL << 20) == 0)
      out = std::to_string(v >> 20) + " MiB";
    else if (k.kind == KnobKind::bytes && v >= (1ULL << 10) && v % (1ULL << 10) == 0)
      out = std::to_string(v >> 10) + " KiB";
    else
      out = std::to_string(v);
  }
  if (!k.fallback.empty()) out += (out.empty() ? "" : ", ") + std::string(k.fallback);
  return out;
}

std::optional<std::uint64_t> read_count(const Knob& k) {
  if (k.kind != KnobKind::count && k.kind != KnobKind::bytes)
    throw Error("knob " + std::string(k.name) + " is not a count");
  const char* v = raw(k.name);
  if (v == nullptr) return std::nullopt;
  return parse_count(k, v);
}

std::optional<double> read_real(const Knob& k) {
  if (k.kind != KnobKind::real) throw Error("knob " + std::string(k.name) + " is not a number");
  const char* v = raw(k.name);
  if (v == nullptr) return std::nullopt;
  char* end = nullptr;
  const double d = std::strtod(v, &end);
  if (end == v || *end != '\0' || !(d >= static_cast<double>(k.min)) ||
      !(d <= static_cast<double>(k.max)))
    refuse(k, v, range_text(k, "a decimal number"));
  return d;
}

std::optional<std::string> read_text(const Knob& k) {
  if (k.kind != KnobKind::choice && k.kind != KnobKind::text)
    throw Error("knob " + std::string(k.name) + " is not text");
  const char* v = raw(k.name);
  if (v == nullptr) return std::nullopt;
  if (k.kind == KnobKind::choice && !is_choice(k, v))
    refuse(k, v, "one of " + std::string(k.choices));
  return std::string(v);
}

std::optional<std::uint64_t> knob_count(std::string_view name) {
  return read_count(knob(name));
}

std::optional<double> knob_real(std::string_view name) {
  return read_real(knob(name));
}

std::optional<std::string> knob_text(std::string_view name) {
  return read_text(knob(name));
}

std::vector<KnobState> knob_states() {
  return knob_states(kLibraryKnobs);
}

std::vector<KnobState> knob_states(std::span<const Knob> table) {
  std::vector<KnobState> out;
  for (const Knob& k : table) {
    KnobState s;
    s.knob = &k;
    if (const char* v = raw(k.name)) {
      s.value = v;
      const std::string why = check(k, v);
      s.source = why.empty() ? "environment" : "INVALID: " + why;
    } else {
      s.value = default_text(k);
      s.source = "default";
    }
    out.push_back(std::move(s));
  }
  return out;
}

namespace {

// Edits (insert, delete, replace) from a to b, for "did you mean".
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

std::string unknown_knob_warning(std::string_view name) {
  std::string_view closest;
  std::size_t best = 3;  // at most two edits away
  for (const Knob& k : kLibraryKnobs)
    if (const std::size_t d = edit_distance(name, k.name); d < best) best = d, closest = k.name;
  std::string out = "tilewire: " + std::string(name) + " is set, but tilewire has no such variable";
  out +=
      closest.empty() ? " (tw-info lists them)" : " (did you mean " + std::string(closest) + "?)";
  return out;
}

void warn_unknown_knobs_once() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (const std::string& u : unknown_knobs())
      std::fprintf(stderr, "%s\n", unknown_knob_warning(u).c_str());
  });
}

std::vector<std::string> unknown_knobs() {
  std::vector<std::string> out;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string_view kv(*e);
    if (!kv.starts_with("TW_")) continue;
    const std::string_view name = kv.substr(0, kv.find('='));
    bool known = false;
    for (const Knob& k : kLibraryKnobs)
      known = known || k.name == name;
    // The test suites and benchmarks have their own table
    // (support/program_knobs.cpp); the soft-RoCE harness, the fuzz runner
    // and the test scripts have variables of their own.
    if (!known && !name.starts_with("TW_TEST_") && !name.starts_with("TW_BENCH_") &&
        !name.starts_with("TW_SOFTROCE_") && !name.starts_with("TW_GUEST_") &&
        !name.starts_with("TW_FUZZ_") && name != "TW_MODEL_IN_GUEST")
      out.emplace_back(name);
  }
  return out;
}

}  // namespace tw::core
