// tw-barrier: barrier latency over the tilewire transport, under tw-run -n N:
// the tree barrier (k = 2..8), with and without the routing-record exchange,
// and the dissemination barrier. Rank 0 times every call; min/median/p99.
//   tw-run -n 4 bench/tw-barrier [-n iters] [-k 2,4,8] [--json]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <vector>

#include "cli.hpp"
#include "options.hpp"
#include "report.hpp"
#include "tilewire/barrier/dissemination_barrier.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/routing/routing_record.hpp"
#include "topology.hpp"

int main(int argc, char** argv) {
  CLI::App app{"tw-barrier: tree and dissemination barrier latency (run under tw-run -n N)"};
  tw::bench::BenchOptions opt;
  opt.iters = 10000;
  opt.warmup = 1000;
  std::vector<int> ks{2, 4, 8};
  std::string uri;
  tw::bench::add_bench_options(app, opt, tw::bench::kIterations, "barriers per configuration");
  app.add_option("-k,--fanout", ks, "tree fan-outs to measure")->delimiter(',');
  app.add_option("-d,--device", uri, "transport URI (default: TW_TRANSPORT, else auto)");
  tw::support::cli::harden(app, "tw-barrier");
  CLI11_PARSE(app, argc, argv);
  const std::size_t iters = opt.iters, warmup = opt.warmup;
  const bool json = opt.json;
  try {
    using namespace tw;
    const verbs::BootstrapConfig cfg = verbs::BootstrapConfig::from_environment();
    verbs::Bootstrap boot(cfg);
    auto dev = verbs::Device::open(uri, verbs::DeviceOptions{cfg.rank, cfg.job_key});
    const bool report = cfg.rank == 0;
    bench::Json w;
    const auto b = tw::core::knob_text("TW_BINDING");
    // Rank 0's value is the job's (TreeBarrier agrees on it).
    const int group = barrier::default_group(cfg.size);
    if (report) {
      if (json) {
        w = {{"program", "tw-barrier"},
             {"transport", verbs::transport_name(dev->transport())},
             {"device", dev->describe()},
             {"ranks", cfg.size},
             {"tree_group", group},
             {"host", bench::host_line()},
             {"binding_rank0", b ? *b : support::current_binding()},
             {"results", bench::Json::array()}};
      } else {
        fmt::print("tw-barrier: {} ranks | {} | rank 0 binding {} | tree group {}{} | {}\n",
                   cfg.size, dev->describe(), b ? *b : support::current_binding(), group,
                   group > 1 ? " (flat within a host: oversubscribed or TW_BARRIER_GROUP)" : "",
                   bench::host_line());
        tw::bench::print_barrier_header();
      }
    }
    auto emit = [&](const std::string& algo, int k, const std::vector<double>& samples) {
      const bench::Stats s = bench::summarize(samples, warmup);
      if (!report) return;
      tw::bench::emit_barrier_row(w, json, algo, std::to_string(k), cfg.size, s);
    };
    std::vector<double> samples;
    samples.reserve(iters + warmup);
    // Times every call of `barrier_under_test`: an exchange of one routing record, or a
    // plain barrier. The deadline is made outside the timed call, as MPI's
    // has none.
    const auto measure = [&](auto& barrier_under_test, bool exchange) {
      routing::RoutingRecord rec;
      rec.rank = cfg.rank;
      samples.clear();
      for (std::size_t i = 0; i < iters + warmup; ++i) {
        const Deadline d = Deadline::after(std::chrono::seconds(30));
        const std::int64_t t0 = now_ns();
        if (exchange) {
          barrier_under_test.exchange(std::as_bytes(std::span(&rec, 1)), d);
        } else {
          barrier_under_test.wait(d);
        }
        samples.push_back(static_cast<double>(now_ns() - t0) / 1000.0);
      }
    };
    const std::size_t record = sizeof(routing::RoutingRecord);
    for (int k : ks) {
      for (bool exchange : {false, true}) {
        barrier::TreeBarrier tb(*dev, boot, exchange ? record : 0, k);
        measure(tb, exchange);
        emit(exchange ? "tree+exchange" : "tree", k, samples);
        boot.barrier();
      }
    }
    for (bool exchange : {false, true}) {
      barrier::DisseminationBarrier db(*dev, boot, exchange ? record : 0);
      measure(db, exchange);
      emit(exchange ? "dissem+exchange" : "dissemination", 2, samples);
      boot.barrier();
    }
    if (report && json) {
      fmt::print("{}\n", w.dump());
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "tw-barrier: {}\n", e.what());
    return 1;
  }
  return 0;
}
