// The command-line layer every tilewire program shares: CLI11 with the
// checks it lacks and one error format, "PROGRAM: --flag VALUE: why".
// CLI11 wraps "-1" into a huge unsigned count and takes "nan" and "inf" as
// numbers; harden() refuses both for every option of a program, and the
// validators here give ranges that name the range.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

namespace tw::support::cli {

// Whole numbers from lo to hi (the bound the option's type allows is
// CLI11's own check).
CLI::Validator Range(std::int64_t lo, std::int64_t hi);
// Finite decimal numbers from lo to hi.
CLI::Validator RealRange(double lo, double hi);
// The same, or one of the words (--budget 2, --budget speed).
CLI::Validator RealRangeOr(double lo, double hi, const std::vector<std::string>& words);

// Call after every option is added: unsigned options refuse a sign, decimal
// ones refuse NaN and infinity, and errors read "PROGRAM: --flag VALUE: why".
void harden(CLI::App& app, const std::string& program);

// "WxH" (or "CxR"): two whole numbers from 1 to max, nothing else; throws
// tw::Error "PROGRAM: FLAG TEXT: why".
struct Pair {
  int a = 0, b = 0;
};
Pair parse_pair(const std::string& program, const std::string& flag, const std::string& text,
                int max);

// Refuses, before anything is allocated, what would need more memory than
// this machine has: throws tw::Error "PROGRAM: WHAT needs N GiB; this
// machine has M GiB".
void require_memory(const std::string& program, const std::string& what, double bytes);

}  // namespace tw::support::cli
