// mpi_pingpong: the MPI peer of tw-pingpong: the same ping-pong latency and
// unidirectional bandwidth over MPI_Send/MPI_Recv, with the same statistics
// and report, so one script can run both side by side:
//   mpirun --allow-run-as-root -np 2 --bind-to core bench/mpi_pingpong -a
#include <fmt/core.h>
#include <mpi.h>
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <vector>

#include "lap_clock.hpp"
#include "options.hpp"
#include "report.hpp"
#include "tilewire/core/clock.hpp"
#include "topology.hpp"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  CLI::App app{"mpi_pingpong: MPI latency and bandwidth between two ranks"};
  tw::bench::BenchOptions opt;
  tw::bench::add_bench_options(app, opt,
                               tw::bench::kSizes | tw::bench::kBandwidth | tw::bench::kWindow);
  if (const auto rc = tw::bench::parse_command_line(app, "mpi_pingpong", argc, argv)) {
    MPI_Finalize();
    return *rc;
  }
  const auto [size, iters, warmup, window, all, bw, json] = opt;
  int rank = 0, nranks = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &nranks);
  if (nranks != 2) {
    if (rank == 0) fmt::print(stderr, "mpi_pingpong: needs exactly 2 ranks\n");
    MPI_Finalize();
    return 2;
  }
  const std::vector<std::size_t> sizes =
      all ? tw::bench::all_sizes() : std::vector<std::size_t>{size};
  std::size_t max_size = 0;
  for (auto s : sizes)
    max_size = std::max(max_size, s);
  std::vector<char> buf(max_size + 64, 1);
  const int peer = 1 - rank;

  char lib[MPI_MAX_LIBRARY_VERSION_STRING];
  int len = 0;
  MPI_Get_library_version(lib, &len);
  std::string libs(lib, static_cast<std::size_t>(len));
  libs = libs.substr(0, libs.find(','));
  const std::string mine = tw::support::current_binding();
  std::vector<char> other(256, 0);
  MPI_Sendrecv(mine.c_str(), static_cast<int>(mine.size() + 1), MPI_CHAR, peer, 7, other.data(),
               256, MPI_CHAR, peer, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);

  tw::bench::RunInfo info;
  info.program = "mpi_pingpong";
  info.test =
      bw ? "MPI_Isend bandwidth (unidirectional)" : "MPI_Send/MPI_Recv latency (half round trip)";
  info.transport = "MPI";
  info.device = libs;
  info.mtu = "-";
  info.binding = "rank 0: " + mine + ", rank 1: " + std::string(other.data());
  if (!bw) info.clock = tw::bench::lap_clock_line();
  info.extra = fmt::format("iterations {} (+{} warm-up dropped){}", iters, warmup,
                           bw ? fmt::format(", window {}", window) : std::string());
  tw::bench::Json w;
  if (rank == 0) {
    if (json) {
      w = tw::bench::json_report(info);
    } else {
      tw::bench::print_header(info, bw);
    }
  }
  std::vector<MPI_Request> reqs(static_cast<std::size_t>(window));
  for (std::size_t s : sizes) {
    MPI_Barrier(MPI_COMM_WORLD);
    std::vector<double> samples;
    samples.reserve(iters + warmup);
    const int n = static_cast<int>(s);
    if (!bw) {
      tw::bench::LapClock clock(samples, 2.0);
      for (std::size_t i = 0; i < iters + warmup; ++i) {
        if (rank == 0) {
          clock.lap();
          MPI_Send(buf.data(), n, MPI_CHAR, peer, 1, MPI_COMM_WORLD);
          MPI_Recv(buf.data(), n, MPI_CHAR, peer, 1, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        } else {
          MPI_Recv(buf.data(), n, MPI_CHAR, peer, 1, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          MPI_Send(buf.data(), n, MPI_CHAR, peer, 1, MPI_COMM_WORLD);
        }
      }
      if (rank == 0) clock.lap();
      if (rank == 0) {
        const auto st = tw::bench::summarize(samples, warmup);
        tw::bench::emit_latency_row(w, json, s, iters, st);
      }
      continue;
    }
    double seconds = 0;
    for (int round = 0; round < 2; ++round) {
      const std::size_t count = round == 0 ? std::max<std::size_t>(warmup, 1) : iters;
      samples.clear();
      const std::int64_t t0 = tw::now_ns();
      std::int64_t last = t0;
      for (std::size_t i = 0; i < count;) {
        const int batch =
            static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(window), count - i));
        for (int k = 0; k < batch; ++k) {
          if (rank == 0) {
            MPI_Isend(buf.data(), n, MPI_CHAR, peer, 2, MPI_COMM_WORLD,
                      &reqs[static_cast<std::size_t>(k)]);
          } else {
            MPI_Irecv(buf.data(), n, MPI_CHAR, peer, 2, MPI_COMM_WORLD,
                      &reqs[static_cast<std::size_t>(k)]);
          }
        }
        MPI_Waitall(batch, reqs.data(), MPI_STATUSES_IGNORE);
        const std::int64_t t = tw::now_ns();
        for (int k = 0; k < batch; ++k)
          samples.push_back(static_cast<double>(t - last) / 1000.0 / batch);
        last = t;
        i += static_cast<std::size_t>(batch);
      }
      char ack = 0;
      if (rank == 0) {
        MPI_Recv(&ack, 1, MPI_CHAR, peer, 3, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      } else {
        MPI_Send(&ack, 1, MPI_CHAR, peer, 3, MPI_COMM_WORLD);
      }
      seconds = static_cast<double>(tw::now_ns() - t0) / 1e9;
    }
    if (rank == 0) {
      const auto st = tw::bench::summarize(samples);
      tw::bench::emit_bandwidth_row(w, json, s, iters, seconds, st);
    }
  }
  if (rank == 0) {
    if (json) {
      fmt::print("{}\n", w.dump());
    } else {
      tw::bench::print_footer();
    }
  }
  MPI_Finalize();
  return 0;
}
