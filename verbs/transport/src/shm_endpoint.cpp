// The shm endpoint: a write is a copy into the peer's mapping, then a
// completion record in the peer's ring (release order: the immediate is never
// seen before the data), then a wake-up if the peer sleeps.
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <unistd.h>
#include <xmmintrin.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <random>
#include <string>

#include "backends.hpp"
#include "shm_backend.hpp"
#include "shm_copy.hpp"
#include "shm_fence.hpp"

namespace tw::verbs::detail {

ShmEndpoint::ShmEndpoint(ShmDevice& dev, ShmCompletionQueue& cq, int peer, std::uint64_t id,
                         const EndpointOptions& opts)
    : Endpoint(peer),
      dev_(dev),
      cq_(cq),
      id_(id),
      recv_capacity_(std::bit_ceil(std::max<std::uint32_t>(opts.recv_depth, 1))),
      recv_block_(dev.arena(), recv_ring_bytes(recv_capacity_)),
      recv_ring_(reinterpret_cast<RecvRing*>(recv_block_.data())),
      liveness_(opts.liveness),
      asymmetric_fence_(asymmetric_fence_ready()) {
  recv_ring_->posted.store(0, std::memory_order_relaxed);
  recv_ring_->consumed.store(0, std::memory_order_relaxed);
  recv_ring_->capacity = recv_capacity_;
  wr_ids_.resize(recv_capacity_);
}

ShmEndpoint::~ShmEndpoint() {
  cq_.detach(this);
  dev_.forget(this);
}

std::vector<std::byte> ShmEndpoint::address() const {
  const ShmAddress a{kHelloMagic, dev_.rank(), id_, dev_.job_hash()};
  std::vector<std::byte> out(sizeof(a));
  std::memcpy(out.data(), &a, sizeof(a));
  return out;
}

ShmHello ShmEndpoint::hello(std::uint64_t to_endpoint) const noexcept {
  ShmHello h{};
  h.magic = kHelloMagic;
  h.version = kLayoutVersion;
  h.job_hash = dev_.job_hash();
  h.from_rank = dev_.rank();
  h.from_endpoint = id_;
  h.to_endpoint = to_endpoint;
  h.arena_base = reinterpret_cast<std::uint64_t>(dev_.arena().base());
  h.arena_capacity = dev_.arena().capacity();
  h.cq_ring_offset = cq_.ring_offset();
  h.recv_ring_offset = recv_block_.offset();
  return h;
}

void ShmEndpoint::connect(std::span<const std::byte> peer_address) {
  if (peer_address.size() != sizeof(ShmAddress)) {
    throw Error("shm connect to rank " + std::to_string(peer()) + ": address of " +
                std::to_string(peer_address.size()) + " bytes is not a shm endpoint address");
  }
  ShmAddress a{};
  std::memcpy(&a, peer_address.data(), sizeof(a));
  dev_.connect(*this, a);
  if (peer_endpoint_ != a.endpoint_id) {
    throw Error("shm connect to rank " + std::to_string(peer()) +
                ": connected by another endpoint of that rank than the address names");
  }
}

void ShmEndpoint::complete(const ShmHello& peer_hello, std::shared_ptr<PeerArena> arena,
                           UniqueFd peer_eventfd, UniqueFd socket) {
  if (!peer_eventfd) {
    // The second descriptor is the eventfd of the peer's completion queue:
    // without it we could not wake a peer that sleeps.
    throw Error("shm handshake with rank " + std::to_string(peer()) + ": no eventfd received");
  }
  peer_arena_ = std::move(arena);
  peer_base_ = peer_arena_->base;
  peer_owner_base_ = peer_arena_->owner_base;
  peer_regions_ = peer_arena_->header()->regions;
  peer_cq_ = reinterpret_cast<RingHeader*>(peer_arena_->base + peer_hello.cq_ring_offset);
  peer_recv_ = reinterpret_cast<RecvRing*>(peer_arena_->base + peer_hello.recv_ring_offset);
  peer_eventfd_ = std::move(peer_eventfd);
  peer_endpoint_ = peer_hello.from_endpoint;
  socket_ = std::move(socket);
  cq_.attach(this);
}

inline std::byte* ShmEndpoint::translate(const RemoteBuffer& dst, std::uint64_t offset,
                                         std::size_t len, Status& st) const noexcept {
  const RegionEntry& e = peer_regions_[dst.rkey & kRegionIndexMask];
  if (dst.rkey == 0 || e.rkey.load(std::memory_order_acquire) != dst.rkey) {
    st = Status::bad_key;
    return nullptr;
  }
  const std::uint64_t at = dst.addr + offset - peer_owner_base_;
  const std::uint64_t lo = e.offset.load(std::memory_order_relaxed);
  const std::uint64_t hi = lo + e.length.load(std::memory_order_relaxed);
  if (dst.addr < peer_owner_base_ || at < lo || at > hi || len > hi - at) {
    st = Status::out_of_range;
    return nullptr;
  }
  st = Status::ok;
  return peer_base_ + at;
}

void ShmEndpoint::prepare_writes(const RemoteBuffer& dst) noexcept {
  if (!connected()) return;
  Status st = Status::ok;
  std::byte* at = translate(dst, 0, dst.length, st);
  if (st == Status::ok && dst.length > 0) Arena::populate(at, dst.length);
}

Status ShmEndpoint::deliver(const Completion& c) noexcept {
  if (!ring_push(peer_cq_, c, peer_cq_head_seen_)) return Status::error;
  notify(peer_cq_, peer_eventfd_.get(), asymmetric_fence_);
  return Status::ok;
}

// A plain write, the latency-critical case: its bytes reach the peer after
// the fewest instructions (every one before the copy's stores retires ahead
// of them), with no receive of the peer's used and no completion unless
// signaled. Sends and writes with an immediate go through post_one().
inline Status ShmEndpoint::write_one(const WorkRequest& wr) noexcept {
  if (const Status st = check_bounds(wr); st != Status::ok) return st;
  Status st = Status::ok;
  std::byte* dst = translate(wr.dst, wr.dst_offset, wr.length, st);
  if (st != Status::ok) return st;
  if (wr.length > 0) copy_into_peer(dst, wr.src->data() + wr.src_offset, wr.length);
  if (wr.length >= kOrderedCopyBytes) _mm_sfence();  // see post_one
  return wr.signaled ? complete_locally(wr.wr_id, wr.op) : Status::ok;
}

Status ShmEndpoint::complete_locally(std::uint64_t wr_id, WorkOp op) noexcept {
  Completion c;
  c.wr_id = wr_id;
  c.peer = peer();
  c.opcode = op == WorkOp::write  ? Opcode::write
             : op == WorkOp::send ? Opcode::send
                                  : Opcode::write_with_imm;
  if (!cq_.push_local(c)) return Status::error;  // our own ring overran: size the queue up
  return Status::ok;
}

Status ShmEndpoint::post_one(const WorkRequest& wr) noexcept {
  if (const Status st = check_bounds(wr); st != Status::ok) return st;
  const std::byte* src = wr.length > 0 ? wr.src->data() + wr.src_offset : nullptr;
  // Only this endpoint advances `consumed`; `posted` is re-read only when
  // the receives we already know of are used up, so the peer's counter
  // line does not bounce on every message.
  const std::uint64_t consumed = peer_consumed_;
  if (peer_posted_ == consumed) {
    peer_posted_ = peer_recv_->posted.load(std::memory_order_acquire);
    if (peer_posted_ == consumed) return Status::no_receive;
  }
  if (wr.op == WorkOp::send) {
    const RecvEntry recv = recv_entries(peer_recv_)[consumed & (peer_recv_->capacity - 1)];
    if (wr.length > recv.length) return Status::too_large;
    if (wr.length > 0) {
      copy_into_peer(peer_base_ + (recv.addr - peer_owner_base_), src, wr.length);
    }
  } else {
    Status st = Status::ok;
    std::byte* dst = translate(wr.dst, wr.dst_offset, wr.length, st);
    if (st != Status::ok) return st;
    copy_into_peer(dst, src, wr.length);
  }
  // Large copies may use non-temporal stores, which x86 does not order with
  // later stores: fence them, or the completion below (a plain store) could
  // be seen before the data it announces.
  if (wr.length >= kOrderedCopyBytes) _mm_sfence();
  Completion c;
  c.wr_id = peer_endpoint_;  // the receiver swaps in the receive's own wr_id
  c.byte_len = static_cast<std::uint32_t>(wr.length);
  c.peer = dev_.rank();
  c.opcode = wr.op == WorkOp::send ? Opcode::recv : Opcode::recv_rdma_with_imm;
  c.imm = wr.imm;
  c.has_imm = wr.op == WorkOp::write_with_imm;
  // Release the receive before the completion is visible: the owner may
  // repost the moment it sees the completion. A full completion ring is an
  // overrun of the peer's queue (fatal on verbs too).
  peer_consumed_ = consumed + 1;
  peer_recv_->consumed.store(consumed + 1, std::memory_order_release);
  if (const Status st = deliver(c); st != Status::ok) return Status::error;
  return wr.signaled ? complete_locally(wr.wr_id, wr.op) : Status::ok;
}

Status ShmEndpoint::post(std::span<const WorkRequest> requests) noexcept {
  if (!connected()) return Status::error;
  if (lost_.load(std::memory_order_relaxed)) return Status::peer_lost;
  for (const WorkRequest& wr : requests) {
    const Status st = wr.op == WorkOp::write ? write_one(wr) : post_one(wr);
    if (st != Status::ok) return st;
  }
  return Status::ok;
}

// write()'s path: the request is built here, where write_one() is inline,
// so it stays in registers instead of being stored for post() to read back.
Status ShmEndpoint::post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                               std::size_t length, const RemoteBuffer& dst,
                               std::uint64_t dst_offset, bool signaled) noexcept {
  if (!connected()) return Status::error;
  if (lost_.load(std::memory_order_relaxed)) return Status::peer_lost;
  const WorkRequest wr{wr_id, WorkOp::write, &src, src_offset, length,
                       dst,   dst_offset,    0,    signaled};
  return write_one(wr);
}

Status ShmEndpoint::post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                              std::size_t length) noexcept {
  RecvEntry e{0, 0, 0};
  if (length > 0) {
    if (buffer == nullptr || offset > buffer->size() || length > buffer->size() - offset) {
      return Status::out_of_range;
    }
    if (buffer->data() < dev_.arena().base() ||
        buffer->data() + buffer->size() > dev_.arena().base() + dev_.arena().capacity()) {
      return Status::out_of_range;  // a receive buffer must be Device::allocate() memory
    }
    e.addr = reinterpret_cast<std::uint64_t>(buffer->data() + offset);
    e.length = length;
  }
  // `consumed_seen_` lags the peer's counter; re-read it only when the ring
  // looks full by the old value.
  const std::uint64_t posted = recv_ring_->posted.load(std::memory_order_relaxed);
  if (posted - consumed_seen_ >= recv_capacity_) {
    consumed_seen_ = recv_ring_->consumed.load(std::memory_order_acquire);
    if (posted - consumed_seen_ >= recv_capacity_) return Status::busy;
  }
  recv_entries(recv_ring_)[posted & (recv_capacity_ - 1)] = e;
  wr_ids_[posted & (recv_capacity_ - 1)] = wr_id;
  recv_ring_->posted.store(posted + 1, std::memory_order_release);
  return Status::ok;
}

}  // namespace tw::verbs::detail
