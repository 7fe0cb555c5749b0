// The dissemination barrier and its Bruck all-gather of records.
#include "tilewire/barrier/dissemination_barrier.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "barrier_setup.hpp"

namespace tw::barrier {
namespace {

using verbs::Completion;
using verbs::Opcode;
using verbs::Status;

// Immediate: round in bits 0-4, epoch parity in bit 5; an abort has bit 31
// and the lost rank in the low 24 bits.
constexpr std::uint32_t kRoundMask = 31;
constexpr int kParityShift = 5;
constexpr std::uint32_t kAbort = 1U << 31;
constexpr std::uint32_t kLowMask = (1U << 24) - 1;

// arrived_ index of a round's signal in an epoch of `parity`.
constexpr std::size_t slot_of(std::uint32_t parity, std::uint32_t round) {
  return std::size_t{parity} * 32 + std::size_t{round};
}

}  // namespace

DisseminationBarrier::DisseminationBarrier(verbs::Device& device, verbs::Bootstrap& boot,
                                           std::size_t record_bytes)
    : boot_(boot), record_bytes_(record_bytes), arrived_(64, 0) {
  if (record_bytes > kMaxRecordBytes) {
    throw Error("dissemination barrier: a record of " + std::to_string(record_bytes) +
                " bytes is larger than the " + std::to_string(kMaxRecordBytes) +
                "-byte slot each rank has");
  }
  const int n = boot.size();
  while ((1 << rounds_) < n)
    ++rounds_;
  std::vector<int> peers;
  for (int j = 0; j < rounds_; ++j) {
    peers.push_back((boot.rank() + (1 << j)) % n);
    peers.push_back(((boot.rank() - (1 << j)) % n + n) % n);
  }
  std::sort(peers.begin(), peers.end());
  peers.erase(std::unique(peers.begin(), peers.end()), peers.end());
  peers.erase(std::remove(peers.begin(), peers.end(), boot.rank()), peers.end());
  // A round sends at most two writes to its peer (a block that wraps); one
  // carries the immediate.
  const int recvs = detail::kRecvsPerPeer;
  cq_ = device.create_completion_queue(static_cast<int>(peers.size()) * recvs * 2 + 64);
  mesh_ = std::make_unique<verbs::Mesh>(
      device, *cq_, boot, peers,
      verbs::EndpointOptions{static_cast<std::uint32_t>(4 * rounds_ + 64),
                             static_cast<std::uint32_t>(recvs * 2)});
  detail::post_receives(*mesh_, recvs);
  const std::size_t table = std::max<std::size_t>(record_bytes_ * static_cast<std::size_t>(n), 64);
  for (int p = 0; p < 2; ++p) {
    table_[p] = device.allocate(table);
    peer_table_[p] = detail::all_remote(boot, *table_[p]);
  }
  boot.barrier();  // every rank's receives are posted before the first epoch
}

DisseminationBarrier::~DisseminationBarrier() = default;

void DisseminationBarrier::run(std::span<const std::byte> mine, Deadline deadline) {
  const std::uint64_t e = epoch_++;
  const int par = static_cast<int>(e & 1);
  const int n = boot_.size();
  const int me = boot_.rank();
  const std::size_t rec = record_bytes_;
  verbs::MemoryRegion& buf = *table_[par];
  if (rec > 0 && !mine.empty())
    std::memcpy(buf.data() + static_cast<std::size_t>(me) * rec, mine.data(), rec);
  for (int j = 0; j < rounds_; ++j) {
    const int step = 1 << j;
    const int to = (me + step) % n;
    const int from = ((me - step) % n + n) % n;
    round_ = j;
    parity_ = par;
    if (gone_ >= 0 && (gone_ == to || gone_ == from)) abort(gone_, gone_why_);
    const auto imm = static_cast<std::uint32_t>(j) | static_cast<std::uint32_t>(par)
                                                         << kParityShift;
    const verbs::RemoteBuffer& dst = peer_table_[par][static_cast<std::size_t>(to)];
    verbs::Endpoint& ep = mesh_->to(to);
    Status st = Status::ok;
    if (rec == 0) {
      st = ep.write_with_imm(0, buf, 0, 0, dst, 0, imm, false);
    } else {
      // The records ending at ours: ranks (me - m, me] mod N, each at its
      // own place; the part that wraps below rank 0 goes first, so the
      // write that carries the immediate is the last on the link (RC
      // places a link's writes in order).
      const int m = std::min(step, n - step);
      const int first = me - m + 1;
      if (first < 0) {
        const auto off = static_cast<std::size_t>(n + first) * rec;
        st = ep.write(0, buf, off, static_cast<std::size_t>(-first) * rec, dst, off, false);
      }
      const auto lo = static_cast<std::size_t>(std::max(first, 0)) * rec;
      const std::size_t len = static_cast<std::size_t>(me + 1) * rec - lo;
      if (st == Status::ok) st = ep.write_with_imm(0, buf, lo, len, dst, lo, imm, false);
    }
    if (st != Status::ok) {
      const verbs::Bootstrap::Blamed b =
          boot_.blame(to, "round " + std::to_string(j) +
                              " to it failed: " + std::string(verbs::status_name(st)));
      abort(b.rank, b.why);
    }
    int& slot = arrived_[slot_of(static_cast<std::uint32_t>(par), static_cast<std::uint32_t>(j))];
    while (slot == 0) {
      Completion batch[16];
      const int got = cq_->wait(batch, detail::liveness_slice(deadline));
      if (got == 0 && boot_.lost_rank() >= 0) abort(boot_.lost_rank(), boot_.lost_reason());
      if (got == 0 && deadline.expired())
        abort(from,
              "no signal from rank " + std::to_string(from) + " in round " + std::to_string(j) +
                  " by the deadline",
              true);
      for (int i = 0; i < got; ++i)
        take(batch[i]);
    }
    --slot;
  }
}

// A peer this rank still needs this epoch: one whose message of this round
// or a later one has not arrived yet, or one it sends to in a later round
// (a peer cannot have finished the epoch without that message).
bool DisseminationBarrier::needed(int peer) const noexcept {
  const int n = boot_.size(), me = boot_.rank();
  for (int j = round_; j < rounds_; ++j) {
    const bool waiting =
        arrived_[slot_of(static_cast<std::uint32_t>(parity_), static_cast<std::uint32_t>(j))] == 0;
    if (waiting && ((me - (1 << j)) % n + n) % n == peer) return true;
    if (j > round_ && (me + (1 << j)) % n == peer) return true;
  }
  return false;
}

void DisseminationBarrier::take(const Completion& c) {
  // A peer that has finished this epoch may close its endpoints (its program
  // ends) while this rank still waits for another: that is a loss only once
  // this rank needs it.
  if (!c.ok()) {
    if (needed(c.peer)) abort_for(c);
    gone_ = c.peer;
    gone_why_ = describe(c);
    return;
  }
  if (c.opcode != Opcode::recv_rdma_with_imm) return;
  if (const verbs::Status st = mesh_->to(c.peer).post_recv(0, nullptr, 0, 0);
      st != verbs::Status::ok)
    abort_for(verbs::repost_failure(c.peer, 0, st));  // the next message would find none
  if ((c.imm & kAbort) != 0)
    abort(static_cast<int>(c.imm & kLowMask), "reported by rank " + std::to_string(c.peer));
  ++arrived_[slot_of((c.imm >> kParityShift) & 1, c.imm & kRoundMask)];
}

// Every rank tells the ranks it sends to, once: from any rank the rounds'
// links r -> r + 2^j reach every other within ceil(log2 N) hops.
void DisseminationBarrier::abort(int lost, const std::string& why, bool timed_out) {
  const int n = boot_.size(), me = boot_.rank();
  if (!aborted_) {
    aborted_ = true;
    for (int j = 0; j < rounds_; ++j) {
      const int to = (me + (1 << j)) % n;
      if (to == me) continue;  // the one held responsible too: it may be alive and wrong
      (void)mesh_->to(to).write_with_imm(0, *table_[0], 0, 0,
                                         peer_table_[0][static_cast<std::size_t>(to)], 0,
                                         kAbort | (static_cast<std::uint32_t>(lost) & kLowMask),
                                         false);  // best effort: it may be gone too
    }
  }
  // "Lost" only for a rank known gone; a deadline is a deadline.
  if (timed_out)
    throw Error("dissemination barrier, epoch " + std::to_string(epoch_) + " on rank " +
                std::to_string(me) + ": deadline passed: " + why +
                " (is that rank alive and in the same frame?)");
  throw Error("dissemination barrier, epoch " + std::to_string(epoch_) + " on rank " +
              std::to_string(me) + ": peer lost: rank " + std::to_string(lost) + " was lost (" +
              (lost == boot_.rank() ? "this rank, held responsible: " : "") + why + ")");
}

void DisseminationBarrier::abort_for(const Completion& failed) {
  const verbs::Bootstrap::Blamed b = boot_.blame(failed.peer, describe(failed));
  abort(b.rank, b.why);
}

void DisseminationBarrier::wait(Deadline deadline) {
  run({}, deadline);
}

std::span<const std::byte> DisseminationBarrier::exchange(std::span<const std::byte> mine,
                                                          Deadline deadline) {
  if (mine.size() != record_bytes_) {
    throw Error("dissemination barrier exchange: record of " + std::to_string(mine.size()) +
                " bytes, the barrier was built for " + std::to_string(record_bytes_));
  }
  run(mine, deadline);
  const verbs::MemoryRegion& buf = *table_[(epoch_ - 1) & 1];
  return {buf.data(), record_bytes_ * static_cast<std::size_t>(boot_.size())};
}

}  // namespace tw::barrier
