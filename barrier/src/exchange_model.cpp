// The exchange model (see exchange_model.hpp).
#include "tilewire/barrier/exchange_model.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "tilewire/barrier/tree_barrier.hpp"

namespace tw::barrier {

ModelParams model_preset(std::string_view name) noexcept {
  ModelParams p;
  // shm: the barriers' messages are write_with_imm, whose half round trip is
  // 0.46-0.47 us here (tw-run -n 2 tw-pingpong --imm), so post + hop = 0.46.
  if (name == "shm") p.hop_us = 0.41, p.overhead_us = 0.05, p.bw_gbs = 10;
  if (name == "rxe") p.hop_us = 20.2, p.overhead_us = 1.0, p.bw_gbs = 0.042;
  if (name == "ib") p.hop_us = 1.5, p.overhead_us = 0.1, p.bw_gbs = 12;
  return p;
}

// The barrier's own choice on one host: flat when the ranks outnumber the
// cores (default_group), else the plain k-ary tree.
int model_group(int n, const ModelParams& p) noexcept {
  if (p.group > 0) return p.group;
  return p.cores > 0 && n > p.cores ? n : 1;
}

// Dissemination: every rank runs the same rounds at once; round j sends the
// min(2^j, N - 2^j) records a rank holds (two writes when the block wraps)
// and ends when the same from r - 2^j has arrived.
double model_dissemination_us(int n, const ModelParams& p, double bytes_per_record) noexcept {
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
double model_tree_us(int n, int k, const ModelParams& p, double bytes_per_record) {
  std::vector<TreeNode> nodes(static_cast<std::size_t>(n));
  for (int r = 0; r < n; ++r)
    nodes[static_cast<std::size_t>(r)] = tree_node(r, n, k, model_group(n, p));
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

}  // namespace tw::barrier
