// TreeBarrier: a combining k-ary tree over RDMA writes that is also the
// all-gather of one fixed-size record per rank (docs/ARCHITECTURE.md, "One frame").
//
// Subtrees cover contiguous rank ranges, so a node forwards its whole
// subtree's records to its parent in one write_with_imm; the root then writes
// the full table down to its children, who forward it. Every rank leaves with
// all N records in rank order after 2 * depth hops, depth ~ log_k N.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "tilewire/barrier/exchange.hpp"
#include "tilewire/barrier/record_size.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::barrier {

// Fan-out default: 4 (a node then waits for at most 4 children, and 4096
// ranks need 6 levels). tw-barrier measures k = 2..8.
inline constexpr int kDefaultFanout = 4;

// The tree shape, a pure function of (rank, size, k, group): the same
// everywhere. Ranks fall into contiguous groups of `group` (the ranks of one
// host); a group's first rank is the parent of the rest of its group, and the
// group leaders form the k-ary tree. group = 1 is the plain k-ary tree.
struct TreeNode {
  int parent = -1;            // -1 at the root
  std::vector<int> children;  // in rank order
  int lo = 0, hi = 0;         // this node's subtree: ranks [lo, hi)
  int depth = 0;              // hops from the root
};
TreeNode tree_node(int rank, int size, int k, int group = 1);
// Depth of the deepest rank.
int tree_depth(int size, int k, int group = 1);

// The group a TreeBarrier uses: TW_BARRIER_GROUP if set (1..size), else the
// ranks on this host when they outnumber its CPUs, else 1. Oversubscribed,
// each level of the tree costs a scheduler hand-off, so one flat level per
// host wins (docs/PERFORMANCE.md, "Oversubscribed barrier"). Not collective:
// TreeBarrier takes rank 0's value.
int default_group(int size);

class TreeBarrier final : public RecordExchange {
 public:
  // Collective: every rank of `boot` constructs it with the same k and size.
  TreeBarrier(verbs::Device& device, verbs::Bootstrap& boot, std::size_t record_bytes,
              int k = kDefaultFanout);
  ~TreeBarrier() override;

  // Plain barrier: returns once every rank has arrived (throws tw::Error
  // naming a lost rank or the peer that did not answer by the deadline).
  void wait(Deadline deadline) override;
  // Barrier with exchange: contributes `mine` (record_bytes) and returns the
  // table of all records in rank order, valid until the next call returns.
  std::span<const std::byte> exchange(std::span<const std::byte> mine, Deadline deadline) override;

  // A layer above found rank `lost` gone: tell the tree (so ranks waiting in
  // the barrier learn its name, not their own deadline) and throw tw::Error.
  [[noreturn]] void report_lost(int lost, const std::string& why) override { abort(lost, why); }

  std::uint64_t epoch() const noexcept { return epoch_; }
  int group() const noexcept { return group_; }
  // What this rank holds for the barrier: one endpoint per tree neighbour,
  // and the two tables of N records it registers.
  int queue_pairs() const noexcept override { return static_cast<int>(neighbours_.size()); }
  std::size_t registered_bytes() const noexcept override {
    return table_[0]->size() + table_[1]->size();
  }
  const TreeNode& node() const noexcept { return node_; }

 private:
  // Neighbours are indexed children first (0..C-1), then the parent (C).
  int neighbour_index(int rank) const noexcept;
  void run(std::span<const std::byte> mine, Deadline deadline);
  // Messages from neighbour k since construction (absolute counts, so no
  // epoch parity): a child's subtree once per epoch, the parent's table
  // `segments_` times per epoch.
  std::uint64_t arrived(int k) const noexcept;
  // Data (maybe none) to neighbour k in one write_with_imm of `type`.
  void send(int k, const verbs::MemoryRegion& buf, std::size_t off, std::size_t len,
            std::uint32_t type);
  // Returns once arrived(k) >= target; throws naming the peer at `expire`.
  struct Stagger;  // the per-call deadlines of the up and down waits
  void await(int k, std::uint64_t target, Stagger& stagger, bool up);
  // Waits for a batch of completions (none by `expire`: the awaited peer is
  // named) and takes them: counts, aborts, lost peers.
  void progress(int awaited, Deadline expire);
  void take(std::span<const verbs::Completion> batch);
  // Tells the neighbours and throws: "peer lost: rank `lost` was lost (why)",
  // or without "peer lost" when this rank only gave up at its deadline.
  [[noreturn]] void abort(int lost, const std::string& why, bool timed_out = false);
  [[noreturn]] void abort_for(const verbs::Completion& failed);

  verbs::Bootstrap& boot_;
  std::size_t record_bytes_;
  int group_ = 1;
  TreeNode node_;
  int max_depth_ = 0;
  std::vector<int> neighbours_;  // ranks, by neighbour index
  std::unique_ptr<verbs::CompletionQueue> cq_;
  std::unique_ptr<verbs::Mesh> mesh_;
  std::unique_ptr<verbs::MemoryRegion> table_[2];   // by epoch parity: N records each
  std::vector<verbs::RemoteBuffer> peer_table_[2];  // by rank
  std::uint64_t epoch_ = 0;
  std::size_t segment_bytes_ = 0;       // down-phase cut-through segment
  int segments_ = 1;                    // segments per table
  std::vector<std::uint64_t> counted_;  // messages received, by neighbour index
};

}  // namespace tw::barrier
