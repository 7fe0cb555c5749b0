// mpi_barrier: the MPI peer of tw-barrier: MPI_Barrier and MPI_Allgather of
// the same 32-byte routing records, timed per call on rank 0, same statistics.
//   mpirun --allow-run-as-root --oversubscribe -np 4 bench/mpi_barrier
#include <fmt/core.h>
#include <mpi.h>
#include <CLI/CLI.hpp>

#include <vector>

#include "options.hpp"
#include "report.hpp"
#include "tilewire/core/clock.hpp"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  CLI::App app{"mpi_barrier: MPI_Barrier and MPI_Allgather latency"};
  tw::bench::BenchOptions opt;
  opt.iters = 10000;
  opt.warmup = 1000;
  tw::bench::add_bench_options(app, opt, tw::bench::kIterations, "calls per operation");
  if (const auto rc = tw::bench::parse_command_line(app, "mpi_barrier", argc, argv)) {
    MPI_Finalize();
    return *rc;
  }
  const std::size_t iters = opt.iters, warmup = opt.warmup;
  const bool json = opt.json;
  int rank = 0, size = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  constexpr int kRecord = 32;  // sizeof(tw::routing::RoutingRecord)
  std::vector<char> mine(kRecord, static_cast<char>(rank)),
      table(static_cast<std::size_t>(kRecord * size));
  tw::bench::Json w;
  if (rank == 0) {
    if (json) {
      w = {{"program", "mpi_barrier"},
           {"ranks", size},
           {"host", tw::bench::host_line()},
           {"results", tw::bench::Json::array()}};
    } else {
      fmt::print("mpi_barrier: {} ranks | {}\n", size, tw::bench::host_line());
      tw::bench::print_barrier_header();
    }
  }
  for (int op = 0; op < 2; ++op) {
    std::vector<double> samples;
    for (std::size_t i = 0; i < iters + warmup; ++i) {
      const std::int64_t t0 = tw::now_ns();
      if (op == 0) {
        MPI_Barrier(MPI_COMM_WORLD);
      } else {
        MPI_Allgather(mine.data(), kRecord, MPI_CHAR, table.data(), kRecord, MPI_CHAR,
                      MPI_COMM_WORLD);
      }
      samples.push_back(static_cast<double>(tw::now_ns() - t0) / 1000.0);
    }
    if (rank != 0) continue;
    const auto s = tw::bench::summarize(samples, warmup);
    const char* name = op == 0 ? "MPI_Barrier" : "MPI_Allgather";
    tw::bench::emit_barrier_row(w, json, name, "-", size, s);
  }
  if (rank == 0 && json) {
    fmt::print("{}\n", w.dump());
  }
  MPI_Finalize();
  return 0;
}
