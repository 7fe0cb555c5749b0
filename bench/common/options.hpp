// The flags the ping-pong and barrier benchmarks share, spelled as perftest
// spells them, in one place: tw-pingpong, shm_floor, mpi_pingpong, tw-barrier
// and mpi_barrier read the same -s/-n/--warmup/-a/--bw/--window/--json.
#pragma once

#include <CLI/CLI.hpp>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "report.hpp"

namespace tw::bench {

struct BenchOptions {
  std::size_t size = 2;  // bytes (perftest's default message)
  std::size_t iters = 1000;
  std::size_t warmup = 100;
  std::uint32_t window = 128;  // bandwidth: outstanding messages (perftest -t)
  bool all = false;            // every size 2 B .. 8 MiB (perftest -a)
  bool bw = false;             // bandwidth instead of latency
  bool json = false;

  std::vector<std::size_t> sizes() const {
    return all ? all_sizes() : std::vector<std::size_t>{size};
  }
};

// Which groups of flags a program takes.
enum BenchFlags : unsigned {
  kIterations = 0,       // -n, --warmup, --json: always
  kSizes = 1U << 0,      // -s, -a
  kBandwidth = 1U << 1,  // --bw
  kWindow = 1U << 2,     // --window
};

// Adds the flags to `app`, bound to `o` (whose values are the defaults).
// `what` names what -n counts ("iterations per size", "calls per operation").
inline void add_bench_options(CLI::App& app, BenchOptions& o, unsigned flags,
                              const std::string& what = "iterations per size") {
  if ((flags & kSizes) != 0) {
    app.add_option("-s,--size", o.size, "message size in bytes")
        ->capture_default_str()
        ->check(tw::support::cli::Range(1, std::int64_t{1} << 30));
    app.add_flag("-a,--all", o.all, "all sizes 2 B .. 8 MiB");
  }
  // What cannot be measured is refused, not printed as a row.
  app.add_option("-n,--iters", o.iters, "measured " + what)
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, std::int64_t{1} << 40));
  app.add_option("--warmup", o.warmup, "iterations run first and dropped")
      ->capture_default_str()
      ->check(tw::support::cli::Range(0, std::int64_t{1} << 40));
  if ((flags & kBandwidth) != 0) app.add_flag("--bw", o.bw, "bandwidth instead of latency");
  if ((flags & kWindow) != 0)
    app.add_option("--window", o.window, "bandwidth: outstanding messages (as perftest -t)")
        ->capture_default_str()
        ->check(tw::support::cli::Range(1, 65536));
  app.add_flag("--json", o.json, "print the report as JSON");
}

// Parses the command line; the exit status when the program should stop
// (--help, a bad flag), else nothing. MPI programs finalize before they go.
inline std::optional<int> parse_command_line(CLI::App& app, const std::string& program, int argc,
                                             char** argv) {
  tw::support::cli::harden(app, program);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return std::nullopt;
}

}  // namespace tw::bench
