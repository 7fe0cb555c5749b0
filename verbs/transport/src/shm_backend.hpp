// The shm backend's classes: its completion queue (a ring in the owner's
// arena that peers push into), its endpoint (a copy into the peer's mapping,
// then a completion record) and its device (arena, listening socket, the
// handshake). Internal to verbs/; the implementations are in shm_*.cpp.
#pragma once

#include <sys/epoll.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "shm_arena.hpp"
#include "shm_fence.hpp"
#include "shm_handshake.hpp"
#include "shm_layout.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::verbs::detail {

// How long one endpoint handshake may take (both peers must call connect).
inline constexpr std::chrono::seconds kConnectTimeout{60};
// Copies from this size up are fenced (see ShmEndpoint::post_one).
inline constexpr std::size_t kOrderedCopyBytes = std::size_t{64} * 1024;
// How long a wait yields its core between polls before it blocks: about ten
// scheduler wake-ups on this class of VM. TW_YIELD_NS; 0 disables.
inline constexpr auto kDefaultYieldNs =
    static_cast<std::int64_t>(core::knob_default("TW_YIELD_NS"));
inline std::int64_t yield_ns_from_env() {
  return static_cast<std::int64_t>(core::knob_count_or("TW_YIELD_NS", kDefaultYieldNs));
}

class ShmDevice;
class ShmEndpoint;

// ---- completion queue ------------------------------------------------------

class ShmCompletionQueue final : public CompletionQueue {
 public:
  ShmCompletionQueue(Arena& arena, int depth)
      : capacity_(std::bit_ceil(static_cast<std::uint32_t>(std::max(depth, 16)))),
        block_(arena, ring_bytes(capacity_)),
        ring_(reinterpret_cast<RingHeader*>(block_.data())) {
    ring_init(ring_, capacity_, !asymmetric_fence_ready());
    eventfd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!eventfd_) throw_errno("eventfd", errno, "(shm completion queue)");
    epoll_.reset(::epoll_create1(EPOLL_CLOEXEC));
    if (!epoll_) throw_errno("epoll_create1", errno, "(shm completion queue)");
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.u64 = 0;  // 0: the eventfd; endpoint id + 1 otherwise
    if (::epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, eventfd_.get(), &ev) != 0)
      throw_errno("epoll_ctl", errno, "(shm completion queue)");
  }

  int poll(std::span<Completion> out) noexcept override;

  int wait(std::span<Completion> out, Deadline deadline) noexcept override;

  RingHeader* ring() const noexcept { return ring_; }
  std::uint64_t ring_offset() const noexcept { return block_.offset(); }
  int eventfd() const noexcept { return eventfd_.get(); }

  // Local completions (our own signaled writes, lost peers).
  bool push_local(const Completion& c) noexcept { return ring_push(ring_, c, local_head_seen_); }

  void attach(ShmEndpoint* ep);
  void detach(ShmEndpoint* ep) noexcept;

 private:
  // The endpoint `id`'s socket polled readable or hung up: the peer closed
  // it (the protocol sends nothing after the handshake), so it died.
  void peer_closed(std::uint64_t id) noexcept;

  std::uint32_t capacity_;
  ArenaBlock block_;
  RingHeader* ring_;
  UniqueFd eventfd_;
  // Endpoints attach and detach (setup) while the owner may be waiting: the
  // wait sleeps in epoll_wait, which needs no lock, on the eventfd and every
  // endpoint's socket; the lock only guards by_id_ for the moment it takes.
  std::mutex attach_mu_;
  UniqueFd epoll_;
  std::vector<ShmEndpoint*> by_id_;  // endpoint id -> endpoint, for receive wr_ids
  std::uint64_t local_head_seen_ = 0;
  std::int64_t yield_ns_ = yield_ns_from_env();
};

// ---- endpoint --------------------------------------------------------------

class ShmEndpoint final : public Endpoint {
 public:
  ShmEndpoint(ShmDevice& dev, ShmCompletionQueue& cq, int peer, std::uint64_t id,
              const EndpointOptions& opts);
  ~ShmEndpoint() override;

  std::vector<std::byte> address() const override;
  void connect(std::span<const std::byte> peer_address) override;
  Status post(std::span<const WorkRequest> requests) noexcept override;
  void prepare_writes(const RemoteBuffer& dst) noexcept override;
  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override;

  std::uint64_t id() const noexcept { return id_; }
  const PeerWatch* liveness() const noexcept { return liveness_; }
  bool connected() const noexcept { return socket_.get() >= 0; }
  int socket() const noexcept { return socket_.get(); }
  int cq_eventfd() const noexcept { return cq_.eventfd(); }
  // Called by the device when the peer's hello (or reply) arrives.
  void complete(const ShmHello& peer, std::shared_ptr<PeerArena> arena, UniqueFd peer_eventfd,
                UniqueFd socket);
  ShmHello hello(std::uint64_t to_endpoint) const noexcept;
  // Called by the completion queue on a hang-up; true the first time.
  bool mark_lost() noexcept { return !lost_.exchange(true); }
  // The wr_id of the oldest unconsumed receive (receives complete in order).
  std::uint64_t take_wr_id() noexcept { return wr_ids_[wr_ids_taken_++ & (recv_capacity_ - 1)]; }

 private:
  Status post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                    std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
                    bool signaled) noexcept override;
  inline Status write_one(const WorkRequest& wr) noexcept;
  Status post_one(const WorkRequest& wr) noexcept;  // a send or a write with an immediate
  Status complete_locally(std::uint64_t wr_id, WorkOp op) noexcept;
  inline std::byte* translate(const RemoteBuffer& dst, std::uint64_t offset, std::size_t len,
                              Status& st) const noexcept;
  Status deliver(const Completion& c) noexcept;

  ShmDevice& dev_;
  ShmCompletionQueue& cq_;
  std::uint64_t id_;
  std::uint32_t recv_capacity_;
  ArenaBlock recv_block_;
  RecvRing* recv_ring_;
  // Set by complete(), read-only afterwards.
  std::shared_ptr<PeerArena> peer_arena_;
  // peer_arena_'s fields, copied here so a post reads them from this object.
  std::byte* peer_base_ = nullptr;
  std::uint64_t peer_owner_base_ = 0;
  const RegionEntry* peer_regions_ = nullptr;
  RingHeader* peer_cq_ = nullptr;
  RecvRing* peer_recv_ = nullptr;
  UniqueFd peer_eventfd_;
  UniqueFd socket_;
  std::uint64_t peer_endpoint_ = 0;
  std::atomic<bool> lost_{false};
  const PeerWatch* liveness_;  // EndpointOptions::liveness
  bool asymmetric_fence_;      // asymmetric_fence_ready(), read once
  // Cached counters of the posted-receive rings (see post_one, post_recv).
  std::uint64_t peer_posted_ = 0;        // peer's posted count as last read
  std::uint64_t peer_consumed_ = 0;      // how many of the peer's receives we used
  std::uint64_t consumed_seen_ = 0;      // our ring's consumed count as last read
  std::uint64_t peer_cq_head_seen_ = 0;  // the peer completion ring's head as last read
  std::vector<std::uint64_t> wr_ids_;    // wr_ids of our posted receives, in order
  std::uint64_t wr_ids_taken_ = 0;
};

// ---- device ----------------------------------------------------------------

class ShmDevice final : public Device {
 public:
  explicit ShmDevice(DeviceOptions opts);
  Transport transport() const noexcept override { return Transport::shm; }
  std::string name() const override { return "shm"; }
  std::string describe() const override {
    return "shm (memfd arena " + std::to_string(arena_.capacity() >> 20) + " MiB reserved, rank " +
           std::to_string(rank()) + ")";
  }
  DeviceLimits limits() const noexcept override {
    return DeviceLimits{static_cast<std::size_t>(arena_.capacity()), 0, 0};
  }
  std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) override {
    return std::make_unique<ShmMemoryRegion>(arena_, bytes, rank());
  }
  std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) override {
    if (data == nullptr && bytes > 0) throw Error("shm register_memory: null buffer");
    return std::make_unique<ShmMemoryRegion>(data, bytes);
  }
  std::unique_ptr<CompletionQueue> create_completion_queue(int depth) override {
    return std::make_unique<ShmCompletionQueue>(arena_, depth);
  }
  std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                            const EndpointOptions& opts) override;

  Arena& arena() noexcept { return arena_; }
  std::uint64_t job_hash() const noexcept { return job_hash_; }
  void forget(ShmEndpoint* ep) noexcept;
  // Connects `ep` to the peer at `addr`: as the client when our (rank, id)
  // is the smaller, else by serving incoming hellos until ep's arrives.
  void connect(ShmEndpoint& ep, const ShmAddress& addr);

 private:
  std::string socket_name(int rank) const;
  void serve_one();  // accept one connection and answer its hello
  std::shared_ptr<PeerArena> map_peer(int rank, const ShmHello& h, UniqueFd fd);

  Arena arena_;
  std::uint64_t job_hash_;
  std::string job_key_;
  UniqueFd listen_;
  std::mutex mu_;
  std::map<std::uint64_t, ShmEndpoint*> endpoints_;
  std::map<int, std::weak_ptr<PeerArena>> peers_;
  std::uint64_t next_id_ = 1;
};

}  // namespace tw::verbs::detail
