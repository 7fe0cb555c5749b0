// The shared command-line layer (cli.hpp).
#include "cli.hpp"

#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "tilewire/core/error.hpp"

namespace tw::support::cli {

namespace {

std::string number_text(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return {buf, r.ptr};
}

// A decimal number's text, whole and finite, or nothing.
bool finite_decimal(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(out);
}

bool whole_number(const std::string& s, std::int64_t& out) {
  const char* first = s.data() + (s.starts_with('+') ? 1 : 0);
  const auto r = std::from_chars(first, s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}

}  // namespace

CLI::Validator Range(std::int64_t lo, std::int64_t hi) {
  const std::string range = std::to_string(lo) + " to " + std::to_string(hi);
  return {[lo, hi, range](std::string& s) -> std::string {
            std::int64_t v = 0;
            if (!whole_number(s, v) || v < lo || v > hi)
              return s + ": expected a whole number from " + range;
            return {};
          },
          "INT in " + range};
}

CLI::Validator RealRangeOr(double lo, double hi, const std::vector<std::string>& words) {
  std::string range = number_text(lo) + " to " + number_text(hi);
  for (const std::string& w : words)
    range += ", or " + w;
  return {[lo, hi, range, words](std::string& s) -> std::string {
            for (const std::string& w : words)
              if (s == w) return {};
            double v = 0;
            if (!finite_decimal(s, v) || v < lo || v > hi)
              return s + ": expected a number from " + range;
            return {};
          },
          "NUMBER in " + range};
}

CLI::Validator RealRange(double lo, double hi) {
  return RealRangeOr(lo, hi, {});
}

void harden(CLI::App& app, const std::string& program) {
  for (CLI::Option* o : app.get_options()) {
    const std::string type = o->get_type_name();
    if (type == "UINT") {
      o->check(CLI::Validator(
          [](std::string& s) -> std::string {
            return s.starts_with('-') ? s + ": expected a whole number, not negative"
                                      : std::string();
          },
          ""));
    } else if (type == "FLOAT") {
      o->check(CLI::Validator(
          [](std::string& s) -> std::string {
            double v = 0;
            return finite_decimal(s, v) ? std::string() : s + ": expected a finite number";
          },
          ""));
    }
  }
  // CLI11 says "--flag: VALUE: why" of a validator and "Could not convert:
  // --flag = VALUE" of a number its type cannot hold; both become
  // "PROGRAM: --flag VALUE: why".
  app.failure_message([program](const CLI::App*, const CLI::Error& e) {
    std::string m = e.what();
    constexpr std::string_view kConvert = "Could not convert: ";
    if (m.starts_with(kConvert)) {
      m.erase(0, kConvert.size());
      if (const auto eq = m.find(" = "); eq != std::string::npos) m.replace(eq, 3, " ");
      m += ": out of range for this flag";
    } else if (const auto colon = m.find(": "); colon != std::string::npos && m.starts_with('-')) {
      m.replace(colon, 2, " ");
    }
    return program + ": " + m + "\n";
  });
}

Pair parse_pair(const std::string& program, const std::string& flag, const std::string& text,
                int max) {
  const auto x = text.find('x');
  std::int64_t a = 0, b = 0;
  if (x == std::string::npos || !whole_number(text.substr(0, x), a) ||
      !whole_number(text.substr(x + 1), b) || a < 1 || b < 1 || a > max || b > max)
    throw Error(program + ": " + flag + " " + text +
                ": expected AxB, two whole numbers from 1 to " + std::to_string(max));
  return {static_cast<int>(a), static_cast<int>(b)};
}

void require_memory(const std::string& program, const std::string& what, double bytes) {
  const double have =
      static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGESIZE));
  if (bytes <= have) return;
  const auto gib = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1f", v / double(1ULL << 30));
    return std::string(buf);
  };
  throw Error(program + ": " + what + " needs " + gib(bytes) + " GiB; this machine has " +
              gib(have) + " GiB");
}

}  // namespace tw::support::cli
