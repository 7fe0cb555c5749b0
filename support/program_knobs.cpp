// The programs' knob table (program_knobs.hpp).
#include "program_knobs.hpp"

#include "tilewire/core/knobs.hpp"

namespace tw::support {
namespace {

using core::KnobKind;
using core::kNoDefault;

// clang-format off
constexpr core::Knob kProgramKnobs[] = {
  // Benchmarks.
  {"TW_BENCH_PAUSES", KnobKind::count, 0, 64, kNoDefault, {}, "chosen per run", "bench (latency loops)",
   "pause instructions between two polls of the latency benchmarks' receive loop (tw-pingpong, "
   "ucx_pingpong, shm_floor alike); unset, each latency run tries 1, 2 and 3 and keeps the fastest "
   "(the report's Poll line); bandwidth loops use 2"},
  // Test suites.
  {"TW_TEST_TRANSPORT", KnobKind::text, 0, 0, kNoDefault, {}, "shm", "tests",
   "transport URIs of the multi-process tests, comma-separated, rank r takes entry r % count"},
  {"TW_TEST_SCALE", KnobKind::real, 0, 1000, kNoDefault, {}, "1", "tests",
   "scales the tests' iteration counts (the soft-RoCE guest runs at 0.01)"},
  {"TW_TEST_SPLIT", KnobKind::text, 0, 0, kNoDefault, {}, "unset (every rank on this host)", "tests",
   "i/h: this is host i of h running the same tests; its jobs fork the ranks r with r % h == i"},
  {"TW_TEST_ROOT", KnobKind::text, 0, 0, kNoDefault, {}, "unset", "tests",
   "host:port of rank 0's root in a split test run (each job takes the next port)"},
  {"TW_TEST_RAIL_DOWN", KnobKind::text, 0, 0, kNoDefault, {}, "unset (the two-rail tests skip)", "tests",
   "a command that takes the two-rail tests' first rail down mid-run (the soft-RoCE rails mode sets it)"},
  {"TW_TEST_RAIL_UP", KnobKind::text, 0, 0, kNoDefault, {}, "unset", "tests",
   "the command that brings that rail back after the test"},
};
// clang-format on

const core::Knob& entry(std::string_view name) {
  return core::knob_in(kProgramKnobs, name, "the programs' knob table (support/program_knobs.cpp)");
}

}  // namespace

std::span<const core::Knob> program_knobs() noexcept {
  return kProgramKnobs;
}

std::optional<std::uint64_t> program_knob_count(std::string_view name) {
  return core::read_count(entry(name));
}

std::optional<double> program_knob_real(std::string_view name) {
  return core::read_real(entry(name));
}

std::optional<std::string> program_knob_text(std::string_view name) {
  return core::read_text(entry(name));
}

}  // namespace tw::support
