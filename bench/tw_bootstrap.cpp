// tw-bootstrap: the set-up collectives through the bootstrap root, under
// tw-run -n N: an all-gather of B bytes a rank (the rendezvous's address
// book, the barriers' memory keys) and an all-to-all where each rank sends
// to K neighbours (the barriers' endpoint addresses), then a tree barrier's
// whole construction. These run once per job, before the first frame; at
// thousands of ranks their cost is the root's. Rank 0 times every call;
// each call starts after a barrier, so a sample is one collective.
//   tw-run -n 64 bench/tw-bootstrap [-n iters] [--bytes 8] [--neighbours 4] [--json]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <vector>

#include "cli.hpp"
#include "options.hpp"
#include "report.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/core/clock.hpp"

namespace {

using namespace tw;

bench::Json row(const std::string& what, std::size_t bytes, const bench::Stats& s) {
  return {{"collective", what}, {"bytes", bytes},           {"iterations", s.count},
          {"t_min_us", s.min},  {"t_typical_us", s.median}, {"t_p99_us", s.p99},
          {"t_max_us", s.max}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tw-bootstrap: the bootstrap root's set-up collectives (run under tw-run -n N)"};
  bench::BenchOptions opt;
  opt.iters = 50;
  opt.warmup = 3;
  std::size_t bytes = 8;
  int neighbours = 4, barriers = 5;
  std::string uri;
  bench::add_bench_options(app, opt, bench::kIterations, "calls of each collective");
  app.add_option("--bytes", bytes, "all-gather: bytes a rank")->capture_default_str();
  app.add_option("--neighbours", neighbours, "all-to-all: ranks each rank sends to")
      ->capture_default_str();
  app.add_option("--barriers", barriers, "tree barriers constructed (timed each)")
      ->capture_default_str();
  app.add_option("-d,--device", uri, "transport URI for the barrier (default: TW_TRANSPORT)");
  tw::support::cli::harden(app, "tw-bootstrap");
  CLI11_PARSE(app, argc, argv);
  try {
    const verbs::BootstrapConfig cfg = verbs::BootstrapConfig::from_environment();
    const std::int64_t boot_start = now_ns();
    verbs::Bootstrap boot(cfg);
    const double boot_us = static_cast<double>(now_ns() - boot_start) / 1e3;
    const auto n = static_cast<std::size_t>(cfg.size);
    const auto me = static_cast<std::size_t>(cfg.rank);
    const auto time = [&](auto&& call, int count) {
      std::vector<double> out;
      for (int i = 0; i < count + static_cast<int>(opt.warmup); ++i) {
        boot.barrier();
        const std::int64_t t0 = now_ns();
        call();
        if (i >= static_cast<int>(opt.warmup))
          out.push_back(static_cast<double>(now_ns() - t0) / 1e3);
      }
      return bench::summarize(out);
    };
    const verbs::Blob mine(bytes, std::byte{1});
    const bench::Stats gather =
        time([&] { (void)boot.allgather(mine); }, static_cast<int>(opt.iters));
    std::vector<verbs::Blob> out(n);
    for (int k = 1; k <= neighbours && static_cast<std::size_t>(k) < n; ++k)
      out[(me + static_cast<std::size_t>(k)) % n].assign(40, std::byte{2});  // an IbvAddress
    const bench::Stats all_to_all =
        time([&] { (void)boot.alltoall(out); }, static_cast<int>(opt.iters));
    auto dev = verbs::Device::open(uri, verbs::DeviceOptions{cfg.rank, cfg.job_key});
    const bench::Stats tree =
        time([&] { barrier::TreeBarrier b(*dev, boot, 32); }, barriers);  // a RoutingRecord
    if (cfg.rank != 0) return 0;
    const std::string settings = fmt::format(
        "{} ranks, all-gather {} B a rank, all-to-all to {} "
        "neighbours of 40 B, {}",
        n, bytes, neighbours, dev->describe());
    if (opt.json) {
      bench::Json j{{"program", "tw-bootstrap"},     {"ranks", n},
                    {"host", bench::host_line()},    {"device", dev->describe()},
                    {"bootstrap_us_rank0", boot_us}, {"results", bench::Json::array()}};
      j["results"].push_back(row("allgather", bytes, gather));
      j["results"].push_back(row("alltoall", 40, all_to_all));
      j["results"].push_back(row("tree_barrier_setup", 0, tree));
      fmt::print("{}\n", j.dump());
      return 0;
    }
    fmt::print("tw-bootstrap: {} | {}\n  bootstrap (rank 0, from construction): {:.0f} us\n",
               settings, bench::host_line(), boot_us);
    fmt::print("  {:<20} {:>10} {:>12} {:>12} {:>12}\n", "collective", "calls", "t_min[us]",
               "t_typical[us]", "t_p99[us]");
    for (const auto& [what, s] : {std::pair{"allgather", gather}, std::pair{"alltoall", all_to_all},
                                  std::pair{"tree barrier set-up", tree}})
      fmt::print("  {:<20} {:>10} {:>12.1f} {:>12.1f} {:>12.1f}\n", what, s.count, s.min, s.median,
                 s.p99);
    return 0;
  } catch (const std::exception& e) {
    fmt::print(stderr, "tw-bootstrap: {}\n", e.what());
    return 1;
  }
}
