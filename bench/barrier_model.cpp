// tw-barrier-model: predicts tree-barrier and routing-record exchange latency
// for N up to 65,536 from measured per-hop figures, with the model of the
// barrier layer (tilewire/barrier/exchange_model.hpp, the one the pipeline
// picks its exchange by), and validates it against measured medians.
//
//   tw-barrier-model --hop-us 1.5 --bw-gbs 12 -N 1024,4096        # an IB cluster
//   tw-barrier-model --preset shm --measured 2:0.67,4:14.1 ...    # validate
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "cli.hpp"
#include "tilewire/barrier/exchange_model.hpp"
#include "tilewire/barrier/tree_barrier.hpp"

namespace {

using tw::barrier::model_dissemination_us;
using tw::barrier::model_tree_us;
using Params = tw::barrier::ModelParams;

struct Result {
  double barrier_us = 0, exchange_us = 0;
  int depth = 0;
};

Result predict(int n, int k, const Params& p) {
  Result r;
  r.depth = tw::barrier::tree_depth(n, k, tw::barrier::model_group(n, p));
  r.barrier_us = model_tree_us(n, k, p, 0);
  r.exchange_us = model_tree_us(n, k, p, p.record_bytes);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tw-barrier-model: tree barrier and exchange latency at scale, from measured hop costs"};
  Params p;
  std::string preset;
  std::vector<int> ns{2, 4, 8, 16, 64, 256, 1024, 4096, 16384, 65536};
  std::vector<int> ks{2, 4, 8, 16};
  std::vector<std::string> measured, measured_dis;
  app.add_option("--preset", preset,
                 "shm | rxe | ib: this host's measured shm hop, the soft-RoCE guest's, a 1.5 us "
                 "InfiniBand hop")
      ->check(CLI::IsMember({"shm", "rxe", "ib"}));
  app.add_option("--hop-us", p.hop_us, "one-way small-write latency, us");
  app.add_option("--overhead-us", p.overhead_us, "sender cost per write, us");
  app.add_option("--bw-gbs", p.bw_gbs, "sender bandwidth, GB/s");
  app.add_option("--record-bytes", p.record_bytes, "bytes per routing record");
  app.add_option("--switch-us", p.switch_us, "wake-up cost of an oversubscribed rank, us");
  app.add_option("--cores", p.cores, "cores the ranks share (0: one each)");
  app.add_option("--segment", p.segment,
                 "cut-through segment of the down phase, bytes (0: store and forward)");
  app.add_option("--group", p.group,
                 "ranks per flat group (default: all of them when they outnumber --cores, as "
                 "the barrier does on one host; else 1)");
  app.add_option("-N,--ranks", ns, "rank counts")->delimiter(',');
  app.add_option("-k,--fanout", ks, "fan-outs")->delimiter(',');
  app.add_option("--measured-dis", measured_dis,
                 "N:us pairs of the measured dissemination barrier to validate against")
      ->delimiter(',');
  app.add_option(
         "--measured", measured,
         "N:us pairs of the measured tree barrier (k = the first fan-out) to validate against")
      ->delimiter(',');
  tw::support::cli::harden(app, "tw-barrier-model");
  CLI11_PARSE(app, argc, argv);
  // Presets: the figures measured on this project's host and guest (see the
  // barrier issue's closing note for the commands).
  // shm: the barriers' messages are write_with_imm, whose half round trip is
  // 0.46-0.47 us here (tw-run -n 2 tw-pingpong --imm), so post + hop = 0.46.
  if (!preset.empty() && app.count("--hop-us") == 0) {
    const Params q = tw::barrier::model_preset(preset);
    p.hop_us = q.hop_us, p.overhead_us = q.overhead_us, p.bw_gbs = q.bw_gbs;
  }

  fmt::print("tw-barrier-model: hop {:.2f} us, post {:.2f} us, {:.3g} GB/s, {} B records, {}, {}\n",
             p.hop_us, p.overhead_us, p.bw_gbs, p.record_bytes,
             p.cores > 0 ? fmt::format("{} cores, wake-up {:.2f} us", p.cores, p.switch_us)
                         : "one core per rank",
             p.segment > 0 ? fmt::format("cut-through {} B segments", p.segment)
                           : "store-and-forward table");
  fmt::print("{:>7} {:>3} {:>6} {:>13} {:>14} {:>10}  {}\n", "N", "k", "depth", "barrier[us]",
             "exchange[us]", "sum[us]", "budgets: barrier < 1000 us, exchange < 166 us");
  for (int n : ns) {
    double best = 1e300;
    int best_k = 0;
    for (int k : ks) {
      const Result r = predict(n, k, p);
      if (r.exchange_us < best) best = r.exchange_us, best_k = k;
      fmt::print("{:>7} {:>3} {:>6} {:>13.2f} {:>14.2f} {:>10.2f}  {}{}\n", n, k, r.depth,
                 r.barrier_us, r.exchange_us, r.barrier_us + r.exchange_us,
                 r.barrier_us < 1000 ? "ok" : "OVER", r.exchange_us < 166 ? " ok" : " OVER");
    }
    fmt::print("{:>7}   best fan-out for the exchange: k = {}\n", n, best_k);
    // Dissemination does not depend on k.
    const double dis_barrier = model_dissemination_us(n, p, 0);
    const double dis_exchange = model_dissemination_us(n, p, p.record_bytes);
    fmt::print(
        "{:>7} dis {:>6} {:>13.2f} {:>14.2f} {:>10.2f}  {}{}  (dissemination rounds; "
        "exchange = Bruck all-gather)\n",
        n, static_cast<int>(std::ceil(std::log2(std::max(n, 1)))), dis_barrier, dis_exchange,
        dis_barrier + dis_exchange, dis_barrier < 1000 ? "ok" : "OVER",
        dis_exchange < 166 ? " ok" : " OVER");
  }
  // Model against measured medians, N:us pairs.
  const auto validate = [&](const std::vector<std::string>& pairs, const std::string& what,
                            auto model_us) {
    if (pairs.empty()) return;
    double worst = 0;
    fmt::print("validation ({}):\n{:>7} {:>13} {:>13} {:>8}\n", what, "N", "measured[us]",
               "model[us]", "error");
    for (const std::string& m : pairs) {
      const auto colon = m.find(':');
      const int n = std::stoi(m.substr(0, colon));
      const double us = std::stod(m.substr(colon + 1));
      const double model = model_us(n);
      const double err = (model - us) / us;
      worst = std::max(worst, std::abs(err));
      fmt::print("{:>7} {:>13.2f} {:>13.2f} {:>7.0f}%\n", n, us, model, 100 * err);
    }
    fmt::print("worst error {:.0f}%\n", 100 * worst);
  };
  const int k = ks.front();
  validate(measured, fmt::format("tree barrier, k = {}", k),
           [&](int n) { return predict(n, k, p).barrier_us; });
  validate(measured_dis, "dissemination barrier",
           [&](int n) { return model_dissemination_us(n, p, 0); });
  return 0;
}
