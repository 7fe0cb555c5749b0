// The combining tree barrier with record exchange.
#include "tilewire/barrier/tree_barrier.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "barrier_setup.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/host.hpp"

namespace tw::barrier {
namespace {

using verbs::Completion;
using verbs::Opcode;
using verbs::Status;

// Immediate: low 24 bits epoch (or the lost rank, for abort), bits 24-25 type.
constexpr std::uint32_t kUp = 1U << 24;
constexpr std::uint32_t kDown = 2U << 24;
constexpr std::uint32_t kAbort = 3U << 24;
constexpr std::uint32_t kTypeMask = 3U << 24;
constexpr std::uint32_t kLowMask = (1U << 24) - 1;

// Down-phase segment: 8 KiB, forwarded as it arrives (cut-through), which
// cuts the modelled 4096-rank exchange by about 3x (docs/PERFORMANCE.md,
// "Barrier at scale"); tables up to 8 KiB travel in one write.
// TW_BARRIER_SEGMENT_BYTES overrides (the tests force small segments).
constexpr std::size_t kDefaultSegmentBytes = core::knob_default("TW_BARRIER_SEGMENT_BYTES");

std::size_t segment_bytes_from_env(std::size_t record_bytes) {
  const auto seg = static_cast<std::size_t>(
      core::knob_count_or("TW_BARRIER_SEGMENT_BYTES", kDefaultSegmentBytes));
  // Whole records per segment, at least one.
  return record_bytes == 0 ? seg : std::max(record_bytes, seg / record_bytes * record_bytes);
}

// The k-ary tree over [0, size): [lo, hi) is rooted at lo, and the rest
// splits into up to k contiguous parts, each a subtree.
TreeNode kary_node(int rank, int size, int k) {
  TreeNode node;
  int lo = 0, hi = size, parent = -1, depth = 0;
  for (;;) {
    const int rest = hi - lo - 1;
    const int parts = std::min(k, rest);
    if (rank == lo) {
      node.parent = parent;
      node.lo = lo;
      node.hi = hi;
      node.depth = depth;
      for (int i = 0, start = lo + 1; i < parts; ++i) {
        node.children.push_back(start);
        start += rest / parts + (i < rest % parts ? 1 : 0);
      }
      return node;
    }
    for (int i = 0, start = lo + 1; i < parts; ++i) {
      const int len = rest / parts + (i < rest % parts ? 1 : 0);
      if (rank >= start && rank < start + len) {
        parent = lo;
        lo = start;
        hi = start + len;
        break;
      }
      start += len;
    }
    ++depth;
  }
}

// Every rank must build the same tree: rank 0's group is the job's (hosts
// may differ in CPUs or in how many ranks they hold).
int agreed_group(verbs::Bootstrap& boot) {
  const auto mine = static_cast<std::int32_t>(default_group(boot.size()));
  const auto all = boot.allgather(std::as_bytes(std::span(&mine, 1)));
  std::int32_t g = 1;
  if (all.empty() || all[0].size() != sizeof(g)) {
    throw Error("tree barrier: rank 0 sent no group size");
  }
  std::memcpy(&g, all[0].data(), sizeof(g));
  return g;
}

}  // namespace

int tree_depth(int size, int k, int group) {
  int depth = 0;
  for (int r = 0; r < size; ++r)
    depth = std::max(depth, tree_node(r, size, k, group).depth);
  return depth;
}

TreeNode tree_node(int rank, int size, int k, int group) {
  if (size < 1 || rank < 0 || rank >= size) {
    throw Error("tree_node: rank " + std::to_string(rank) + " is not in a job of " +
                std::to_string(size));
  }
  if (k < 1) throw Error("tree barrier: fan-out k = " + std::to_string(k) + " must be at least 1");
  if (group < 1) {
    throw Error("tree barrier: group of " + std::to_string(group) + " ranks must be at least 1");
  }
  // The leaders' tree, over group indices, mapped back to ranks.
  const int groups = (size + group - 1) / group;
  const int leader = rank / group * group;
  const TreeNode g = kary_node(rank / group, groups, k);
  if (rank != leader) {
    TreeNode node;
    node.parent = leader;
    node.lo = rank;
    node.hi = rank + 1;
    node.depth = g.depth + 1;
    return node;
  }
  TreeNode node;
  node.parent = g.parent < 0 ? -1 : g.parent * group;
  node.lo = rank;
  node.hi = std::min(size, g.hi * group);
  node.depth = g.depth;
  for (int r = rank + 1; r < std::min(size, rank + group); ++r)
    node.children.push_back(r);
  for (int c : g.children)
    node.children.push_back(c * group);
  return node;
}

int default_group(int size) {
  if (const auto set = core::knob_count("TW_BARRIER_GROUP")) {
    if (*set > static_cast<std::uint64_t>(std::max(size, 1)))
      throw Error("TW_BARRIER_GROUP=" + std::to_string(*set) + ": expected a count in 1.." +
                  std::to_string(std::max(size, 1)) + " (the job has " + std::to_string(size) +
                  " ranks)");
    return static_cast<int>(*set);
  }
  return verbs::oversubscribed() ? std::clamp(verbs::local_ranks(), 1, std::max(size, 1)) : 1;
}

TreeBarrier::TreeBarrier(verbs::Device& device, verbs::Bootstrap& boot, std::size_t record_bytes,
                         int k)
    : boot_(boot),
      record_bytes_(record_bytes),
      group_(agreed_group(boot)),
      node_(tree_node(boot.rank(), boot.size(), k, group_)),
      max_depth_(tree_depth(boot.size(), k, group_)) {
  if (record_bytes > kMaxRecordBytes) {
    throw Error("tree barrier: a record of " + std::to_string(record_bytes) +
                " bytes is larger than the " + std::to_string(kMaxRecordBytes) +
                "-byte slot each rank has");
  }
  neighbours_ = node_.children;
  if (node_.parent >= 0) neighbours_.push_back(node_.parent);
  counted_.assign(neighbours_.size(), 0);
  const std::size_t table =
      std::max<std::size_t>(record_bytes_ * static_cast<std::size_t>(boot.size()), 1);
  segment_bytes_ = segment_bytes_from_env(record_bytes_);
  const std::size_t table_bytes = record_bytes_ * static_cast<std::size_t>(boot.size());
  segments_ =
      table_bytes == 0 ? 1 : static_cast<int>((table_bytes + segment_bytes_ - 1) / segment_bytes_);
  // A parent sends `segments_` messages per epoch down each link.
  const int recvs = detail::kRecvsPerPeer + segments_;
  const auto sends = static_cast<std::uint32_t>(
      std::max<std::size_t>(64, static_cast<std::size_t>(segments_) * node_.children.size() + 16));
  cq_ = device.create_completion_queue(
      static_cast<int>((node_.children.size() + 1) * static_cast<std::size_t>(recvs) * 2 + 64));
  mesh_ = std::make_unique<verbs::Mesh>(
      device, *cq_, boot, neighbours_,
      verbs::EndpointOptions{sends, static_cast<std::uint32_t>(recvs * 2)});
  detail::post_receives(*mesh_, recvs);
  for (int p = 0; p < 2; ++p) {
    table_[p] = device.allocate(table);
    peer_table_[p] = detail::all_remote(boot, *table_[p]);
  }
  boot.barrier();  // every rank's receives are posted before the first epoch
}

TreeBarrier::~TreeBarrier() = default;

int TreeBarrier::neighbour_index(int rank) const noexcept {
  const auto it = std::find(neighbours_.begin(), neighbours_.end(), rank);
  return it == neighbours_.end() ? -1 : static_cast<int>(it - neighbours_.begin());
}

void TreeBarrier::abort(int lost, const std::string& why, bool timed_out) {
  // Tell the neighbours, so ranks that are not next to the lost one learn
  // its name too instead of waiting for their own deadline. The one held
  // responsible too: it may be alive and wrong (a layout it predicted
  // differently) and already waiting here; a dead one's write just fails.
  for (int p : mesh_->peers()) {
    (void)mesh_->to(p).write_with_imm(
        0, *table_[0], 0, 0, peer_table_[0][static_cast<std::size_t>(p)], 0,
        kAbort | (static_cast<std::uint32_t>(lost) & kLowMask), false);
  }
  // "Lost" only for a rank known gone; a deadline is a deadline (the rank
  // may be alive and late, or in another frame).
  if (timed_out)
    throw Error("tree barrier, epoch " + std::to_string(epoch_) + " on rank " +
                std::to_string(boot_.rank()) + ": deadline passed: " + why +
                " (is that rank alive and in the same frame?)");
  throw Error("tree barrier, epoch " + std::to_string(epoch_) + " on rank " +
              std::to_string(boot_.rank()) + ": peer lost: rank " + std::to_string(lost) +
              " was lost (" + (lost == boot_.rank() ? "this rank, held responsible: " : "") + why +
              ")");
}

void TreeBarrier::abort_for(const Completion& failed) {
  const verbs::Bootstrap::Blamed b = boot_.blame(failed.peer, describe(failed));
  abort(b.rank, b.why);
}

std::uint64_t TreeBarrier::arrived(int k) const noexcept {
  return counted_[static_cast<std::size_t>(k)];
}

void TreeBarrier::take(std::span<const Completion> batch) {
  for (const Completion& c : batch) {
    if (!c.ok()) abort_for(c);
    if (c.opcode != Opcode::recv_rdma_with_imm) continue;
    if (const verbs::Status st = mesh_->to(c.peer).post_recv(0, nullptr, 0, 0);
        st != verbs::Status::ok)
      abort_for(verbs::repost_failure(c.peer, 0, st));  // the next message would find none
    const std::uint32_t type = c.imm & kTypeMask;
    if (type == kAbort) {
      abort(static_cast<int>(c.imm & kLowMask), "reported by rank " + std::to_string(c.peer));
    }
    const int k = neighbour_index(c.peer);
    if (k >= 0) ++counted_[static_cast<std::size_t>(k)];  // kUp from a child, kDown from the parent
  }
}

void TreeBarrier::progress(int awaited, Deadline expire) {
  Completion batch[16];
  for (;;) {
    const int n = cq_->wait(batch, detail::liveness_slice(expire));
    if (n > 0) return take({batch, static_cast<std::size_t>(n)});
    if (const int lost = boot_.lost_rank(); lost >= 0) abort(lost, boot_.lost_reason());
    if (expire.expired())
      abort(awaited, "no message from rank " + std::to_string(awaited) + " by the deadline", true);
  }
}

void TreeBarrier::send(int k, const verbs::MemoryRegion& buf, std::size_t off, std::size_t len,
                       std::uint32_t type) {
  const int peer = neighbours_[static_cast<std::size_t>(k)];
  const std::uint64_t e = epoch_ - 1;  // run() has moved on to the next epoch
  const auto imm = type | (static_cast<std::uint32_t>(e) & kLowMask);
  const Status st = mesh_->to(peer).write_with_imm(
      0, buf, off, len, peer_table_[e & 1][static_cast<std::size_t>(peer)], off, imm, false);
  if (st != Status::ok) {
    const verbs::Bootstrap::Blamed b = boot_.blame(peer, std::string(verbs::status_name(st)));
    abort(b.rank, b.why);
  }
}

// When a rank dies and the transport does not say so (RC on some devices
// only times out), every rank would hit the same deadline and name its own
// neighbour. Staggered expiry makes the nearest rank give up first: waits for
// children expire deepest first, all before any wait for the parent, which
// expire shallowest first; the first to expire tells the others. Worked out
// only when a wait has to sleep: a clock read costs tens of ns in a VM, a
// fair share of a shared-memory barrier.
struct TreeBarrier::Stagger {
  Deadline deadline;
  int max_depth, depth;
  bool known = false;
  Deadline up = Deadline::never(), down = Deadline::never();

  Deadline get(bool for_up) {
    if (!known) {
      const std::int64_t now = now_ns();
      const std::int64_t levels = 2 * std::int64_t{max_depth} + 2;
      const std::int64_t left = deadline.at_ns() == INT64_MAX
                                    ? 60'000'000'000
                                    : std::max<std::int64_t>(deadline.at_ns() - now, 0);
      const std::int64_t step = std::min<std::int64_t>(100'000'000, left / levels);
      const std::int64_t base = now + left - (levels - 1) * step;
      up = Deadline::at(base + (max_depth - depth) * step);
      down = Deadline::at(base + (max_depth + 1 + depth) * step);
      known = true;
    }
    return for_up ? up : down;
  }
};

void TreeBarrier::await(int k, std::uint64_t target, Stagger& stagger, bool up) {
  const int peer = neighbours_[static_cast<std::size_t>(k)];
  // A brief poll first: most messages are on their way (not when ranks
  // outnumber cores: then spinning only delays the peer we wait for).
  const int polls = cq_->spin_ns() > 0 ? 64 : 0;
  for (int i = 0; i < polls && arrived(k) < target; ++i) {
    Completion batch[16];
    const int n = cq_->poll(batch);
    if (n > 0) take({batch, static_cast<std::size_t>(n)});
  }
  while (arrived(k) < target)
    progress(peer, stagger.get(up));
}

void TreeBarrier::run(std::span<const std::byte> mine, Deadline deadline) {
  const std::uint64_t e = epoch_++;
  const int par = static_cast<int>(e & 1);
  verbs::MemoryRegion& buf = *table_[par];
  const std::size_t rec = record_bytes_;
  if (rec > 0 && !mine.empty())  // wait(): a plain barrier carries no record
    std::memcpy(buf.data() + static_cast<std::size_t>(boot_.rank()) * rec, mine.data(), rec);

  Stagger stagger{deadline, max_depth_, node_.depth};
  const int children = static_cast<int>(node_.children.size());
  const int parent = node_.parent >= 0 ? children : -1;  // the parent's neighbour index
  const auto segs = static_cast<std::uint64_t>(segments_);
  const std::size_t all = static_cast<std::size_t>(boot_.size()) * rec;
  const auto send_segment = [&](int j) {
    const std::size_t off = static_cast<std::size_t>(j) * segment_bytes_;
    const std::size_t len = all == 0 ? 0 : std::min(segment_bytes_, all - off);
    for (int c = 0; c < children; ++c)
      send(c, buf, off, len, kDown);
  };

  // Two ranks: the root sends its own record down before waiting (only that:
  // the child's place holds the child's record), so both directions cross
  // at once and the exchange takes one hop, not two.
  const bool pair = boot_.size() == 2 && parent < 0 && segments_ == 1;
  if (pair) send(0, buf, 0, rec, kDown);
  // Up: every child's subtree (once per epoch), then ours in one write.
  for (int c = 0; c < children; ++c)
    await(c, e + 1, stagger, true);
  if (parent >= 0) {
    const std::size_t off = static_cast<std::size_t>(node_.lo) * rec;
    const std::size_t len = static_cast<std::size_t>(node_.hi - node_.lo) * rec;
    send(parent, buf, off, len, kUp);
  }
  // Down: the table to every child, segment by segment; a non-root forwards
  // each segment as it arrives (a link's writes land in order, so the j-th
  // count announces segment j).
  if (parent >= 0) {
    for (int j = 0; j < segments_; ++j) {
      await(parent, e * segs + static_cast<std::uint64_t>(j) + 1, stagger, false);
      send_segment(j);
    }
  } else if (!pair) {
    for (int j = 0; j < segments_; ++j)
      send_segment(j);
  }
}

void TreeBarrier::wait(Deadline deadline) {
  run({}, deadline);
}

std::span<const std::byte> TreeBarrier::exchange(std::span<const std::byte> mine,
                                                 Deadline deadline) {
  if (mine.size() != record_bytes_) {
    throw Error("tree barrier exchange: record of " + std::to_string(mine.size()) +
                " bytes, the barrier was built for " + std::to_string(record_bytes_));
  }
  run(mine, deadline);
  const verbs::MemoryRegion& buf = *table_[(epoch_ - 1) & 1];
  return {buf.data(), record_bytes_ * static_cast<std::size_t>(boot_.size())};
}

}  // namespace tw::barrier
