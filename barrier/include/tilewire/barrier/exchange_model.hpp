// The latency model of the two record exchanges (tree, dissemination) at
// any N, from per-hop figures: what tw-barrier-model prints and what the
// pipeline picks its exchange by (docs/PERFORMANCE.md, "Barrier at scale").
//
// Event times in dependency order over the real tree shape (tree_node, the
// function the barrier uses): a node sends up once every child's subtree has
// arrived, the root sends the table down, each node forwards it on arrival.
// The only contention modelled is at each end: posting a write costs `o`, a
// sender's bytes leave one write after another at bandwidth B, and a
// parent's link takes its children's subtrees one after another at B too.
// Oversubscribed hosts (ranks > cores) add a delay per hop, w = s (m - 1)
// with m ranks per core (fitted on this project's host: s = 5.0 us).
#pragma once

#include <cstddef>
#include <string_view>

namespace tw::barrier {

struct ModelParams {
  double hop_us = 1.5;       // one-way latency of a small RDMA write
  double overhead_us = 0.1;  // sender's cost to post one write
  double bw_gbs = 12.0;      // bytes per ns the sender's link moves
  double record_bytes = 32;  // one routing record
  double switch_us = 0;      // wake-up cost of an oversubscribed rank (s)
  int cores = 0;             // 0: one core per rank (no oversubscription)
  std::size_t segment = 0;   // down-phase cut-through segment, bytes (0: whole table)
  int group = -1;            // ranks per flat group; -1: as the barrier picks on one host
};
// The figures measured on this project's host and guest: "shm" (this
// host's write_with_imm half round trip, 0.46 us), "rxe" (the soft-RoCE
// guest), "ib" (a 1.5 us InfiniBand hop); anything else: the defaults.
ModelParams model_preset(std::string_view name) noexcept;

// The tree's flat group on one host: all ranks when they outnumber the cores.
int model_group(int n, const ModelParams& p) noexcept;
// Time the last rank leaves one call: `bytes_per_record` 0 is the plain barrier.
double model_tree_us(int n, int k, const ModelParams& p, double bytes_per_record);
double model_dissemination_us(int n, const ModelParams& p, double bytes_per_record) noexcept;

}  // namespace tw::barrier
