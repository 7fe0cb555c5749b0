// tw-barrier-model: predicts tree-barrier and routing-record exchange latency
// for N up to 65,536 from measured per-hop figures (issue: barrier scaling
// model). Event times are computed in dependency order over the real tree
// shape (barrier::tree_node, the same function the barrier uses): a node
// sends up once every child's subtree has arrived, the root sends the table
// down, each node forwards it on arrival. The only contention modelled is at
// each end: posting a write costs `o`, a sender's bytes leave one write
// after another at bandwidth B, and a parent's link takes its children's
// subtrees one after another at B too. Oversubscribed hosts (ranks > cores)
// add a delay per hop, w = s * (m - 1) with m ranks per core: a message lands
// on a core where the other m - 1 ranks are runnable, and waits take turns by
// yielding, so the receiver runs after each of them had its slice (fitted on
// this host: s = 5.0 us from N = 3 and 4 once waits stopped spinning when
// oversubscribed, 6.5 us before; see the barrier issue's note).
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

#include "tilewire/barrier/tree_barrier.hpp"

namespace {

struct Params {
  double hop_us = 1.5;       // one-way latency of a small RDMA write
  double overhead_us = 0.1;  // sender's cost to post one write
  double bw_gbs = 12.0;      // bytes per ns the sender's link moves
  double record_bytes = 32;  // one routing record
  double switch_us = 0;      // wake-up cost of an oversubscribed rank (s)
  int cores = 0;             // 0: one core per rank (no oversubscription)
  std::size_t segment = 0;   // down-phase cut-through segment, bytes (0: whole table)
  int group = -1;            // ranks per flat group; -1: as the barrier picks on one host
};

// The barrier's own choice on one host: flat when the ranks outnumber the
// cores (barrier::default_group), else the plain k-ary tree.
int group_for(int n, const Params& p) {
  if (p.group > 0) return p.group;
  return p.cores > 0 && n > p.cores ? n : 1;
}

struct Result {
  double barrier_us = 0, exchange_us = 0;
  int depth = 0;
};

// Dissemination: every rank runs the same rounds at once; round j sends the
// min(2^j, N - 2^j) records a rank holds (two writes when the block wraps)
// and ends when the same from r - 2^j has arrived.
double simulate_dissemination(int n, const Params& p, double bytes_per_record) {
  const double per_byte_us = 1.0 / (p.bw_gbs * 1e3);
  const int m = p.cores > 0 ? (n + p.cores - 1) / p.cores : 1;
  const double wake = m > 1 ? p.switch_us * (m - 1) : 0.0;
  double t = 0;
  for (int step = 1; step < n; step *= 2) {
    const int records = std::min(step, n - step);
    const int writes = bytes_per_record > 0 && records > 1 ? 2 : 1;  // a wrap, most ranks
    t += writes * p.overhead_us + records * bytes_per_record * per_byte_us + p.hop_us + wake;
  }
  return t;
}

// Time the last rank leaves, for one call with `bytes_per_record` (0: plain barrier).
double simulate(int n, int k, const Params& p, double bytes_per_record) {
  std::vector<tw::barrier::TreeNode> nodes(static_cast<std::size_t>(n));
  for (int r = 0; r < n; ++r)
    nodes[static_cast<std::size_t>(r)] = tw::barrier::tree_node(r, n, k, group_for(n, p));
  const double per_byte_us = 1.0 / (p.bw_gbs * 1e3);  // GB/s -> bytes per us
  const int m = p.cores > 0 ? (n + p.cores - 1) / p.cores : 1;
  const double wake = m > 1 ? p.switch_us * (m - 1) : 0.0;
  // Up: a node is ready once all its children's subtrees have arrived.
  std::vector<double> up_arrival(static_cast<std::size_t>(n), 0.0),
      ready(static_cast<std::size_t>(n), 0.0);
  std::vector<double> up_bytes(static_cast<std::size_t>(n), 0.0);
  for (int r = n - 1; r >= 0; --r) {  // children have larger ranks than their parent
    const auto& node = nodes[static_cast<std::size_t>(r)];
    // The children's subtrees share this node's incoming link, earliest first.
    std::vector<std::pair<double, double>> in;  // (arrival if alone, bytes)
    for (int c : node.children)
      in.emplace_back(up_arrival[static_cast<std::size_t>(c)],
                      up_bytes[static_cast<std::size_t>(c)]);
    std::sort(in.begin(), in.end());
    double t = 0, link = 0;
    for (const auto& [arrive, bytes] : in) {
      link = std::max(link, arrive - bytes * per_byte_us) + bytes * per_byte_us;
      t = std::max(t, std::max(arrive, link));
    }
    ready[static_cast<std::size_t>(r)] = t;
    if (node.parent >= 0) {
      const double bytes = std::max(8.0, bytes_per_record * (node.hi - node.lo));
      up_bytes[static_cast<std::size_t>(r)] = bytes;
      up_arrival[static_cast<std::size_t>(r)] =
          t + p.overhead_us + p.hop_us + bytes * per_byte_us + wake;
    }
  }
  // Two ranks: the barrier sends both directions at once (one hop).
  if (n == 2) {
    const double bytes = std::max(8.0, bytes_per_record);
    return std::max(up_arrival[1], p.overhead_us + p.hop_us + bytes * per_byte_us + wake);
  }
  // Down: the root's table (or release) to each child, children in turn;
  // a child forwards as the table arrives (in segments when cut-through).
  const double table = std::max(8.0, bytes_per_record * n);
  const std::size_t segs =
      p.segment > 0 && bytes_per_record > 0
          ? static_cast<std::size_t>(std::ceil(table / static_cast<double>(p.segment)))
          : 1;
  const double seg_bytes = table / static_cast<double>(segs);
  // arrival[r][j]: segment j at rank r. Kept per rank: the last segment time
  // and the per-segment schedule of its parent's sends.
  std::vector<std::vector<double>> have(static_cast<std::size_t>(n));
  have[0].assign(segs, ready[0]);
  double last = ready[0];
  for (int r = 0; r < n; ++r) {
    const auto& node = nodes[static_cast<std::size_t>(r)];
    if (node.parent < 0 && r != 0) continue;
    double busy = 0;  // this sender's link is free from here
    for (std::size_t j = 0; j < segs; ++j) {
      for (int c : node.children) {
        auto& hc = have[static_cast<std::size_t>(c)];
        if (hc.empty()) hc.assign(segs, 0.0);
        const double depart = std::max(have[static_cast<std::size_t>(r)][j], busy) + p.overhead_us;
        busy = depart + seg_bytes * per_byte_us;
        hc[j] = busy + p.hop_us + wake;
      }
    }
    last = std::max(last, have[static_cast<std::size_t>(r)].back());
  }
  return last;
}

Result predict(int n, int k, const Params& p) {
  Result r;
  r.depth = tw::barrier::tree_depth(n, k, group_for(n, p));
  r.barrier_us = simulate(n, k, p, 0);
  r.exchange_us = simulate(n, k, p, p.record_bytes);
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
  CLI11_PARSE(app, argc, argv);
  // Presets: the figures measured on this project's host and guest (see the
  // barrier issue's closing note for the commands).
  // shm: the barriers' messages are write_with_imm, whose half round trip is
  // 0.46-0.47 us here (tw-run -n 2 tw-pingpong --imm), so post + hop = 0.46.
  if (preset == "shm" && app.count("--hop-us") == 0)
    p.hop_us = 0.41, p.overhead_us = 0.05, p.bw_gbs = 10;
  if (preset == "rxe" && app.count("--hop-us") == 0)
    p.hop_us = 20.2, p.overhead_us = 1.0, p.bw_gbs = 0.042;
  if (preset == "ib" && app.count("--hop-us") == 0)
    p.hop_us = 1.5, p.overhead_us = 0.1, p.bw_gbs = 12;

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
    const double dis_barrier = simulate_dissemination(n, p, 0);
    const double dis_exchange = simulate_dissemination(n, p, p.record_bytes);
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
           [&](int n) { return simulate_dissemination(n, p, 0); });
  return 0;
}
