// Two rails (ibverbs:A+B, internal to verbs/): a device of two RDMA ports
// whose connections each run on one rail and move to the other when theirs
// fails, with nothing lost and nothing delivered twice.
//
// Every region is registered on both rails (RemoteBuffer::rail_rkey carries
// the second key) and every connection has a queue pair on each, both
// connected at setup, so moving needs no handshake: the side whose rail
// fails switches its sends to the other queue pair and redoes the work
// requests that had not completed. What it redoes may have landed already
// (the failure took the acknowledgement): before the redone requests it
// writes the peer how many of its write_with_imm were acknowledged, and the
// peer, at the first immediate on the new rail, drops as many replays as it
// had received beyond that count. Writes without an immediate are redone as
// they are: to the same place, reading their source again (tilewire's own
// such writes are counters that only grow or slots whose sequence the
// reader checks; a caller whose source changes before the write completes
// may see the newer bytes land). Requests are signaled every
// kSignalEvery (and where the caller asks): a signaled completion retires
// the log up to it, and what a move redoes beyond what had landed is what
// the count and the idempotent writes absorb.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "ibverbs_backend.hpp"

namespace tw::verbs::detail {

class RailDevice;
class RailCompletionQueue;

class RailMemoryRegion final : public MemoryRegion {
 public:
  RailMemoryRegion(std::byte* data, std::size_t size, std::array<MrHandle, kMaxRails> mrs,
                   bool owns_pages, int owner);
  ~RailMemoryRegion() override;
  RailMemoryRegion(const RailMemoryRegion&) = delete;
  RailMemoryRegion& operator=(const RailMemoryRegion&) = delete;
  RemoteBuffer remote() const override {
    return RemoteBuffer{
        reinterpret_cast<std::uint64_t>(data()), size(), mrs_[0]->rkey, owner_, mrs_[1]->rkey, 0};
  }

 private:
  std::array<MrHandle, kMaxRails> mrs_;
  bool owns_;
  int owner_;
};

class RailDevice final : public Device {
 public:
  RailDevice(const Uri& uri, const DeviceOptions& opts);
  Transport transport() const noexcept override { return Transport::ibverbs; }
  std::string name() const override {
    return rails_[0]->name() + "+" + rails_[1]->name().substr(8);
  }
  std::string describe() const override;
  DeviceLimits limits() const noexcept override;
  std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) override {
    return allocate_with(bytes, IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE);
  }
  std::unique_ptr<MemoryRegion> allocate_local(std::size_t bytes) override {
    return allocate_with(bytes, IBV_ACCESS_LOCAL_WRITE);
  }
  std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) override;
  std::unique_ptr<CompletionQueue> create_completion_queue(int depth) override;
  std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                            const EndpointOptions& opts) override;

  IbvDevice& rail(std::size_t r) const noexcept { return *rails_[r]; }
  // Whether rail r's port is up, as its async events last said.
  bool rail_up(std::size_t r) const noexcept { return up_[r]; }
  void set_rail_up(std::size_t r, bool up) noexcept { up_[r] = up; }
  std::uint64_t connections_moved() const noexcept override { return moved_; }
  void count_move() noexcept { ++moved_; }
  // The rail's async events go to whichever reader takes them first, so the
  // device hands them to every connection on it, whatever its queue.
  void attach(RailEndpoint* ep) { endpoints_.push_back(ep); }
  void detach(RailEndpoint* ep) noexcept;
  void drain_async_events(std::size_t r) noexcept;

 private:
  std::unique_ptr<MemoryRegion> allocate_with(std::size_t bytes, int access);
  std::array<MrHandle, kMaxRails> register_all(void* p, std::size_t len, int access);

  std::array<std::unique_ptr<IbvDevice>, kMaxRails> rails_;
  std::array<bool, kMaxRails> up_{true, true};
  std::uint64_t moved_ = 0;
  std::vector<RailEndpoint*> endpoints_;
};

// One completion queue per rail behind one queue: poll() takes from both,
// wait() blocks on both channels and both devices' async events.
class RailCompletionQueue final : public CompletionQueue {
 public:
  RailCompletionQueue(RailDevice& dev, int depth);
  int poll(std::span<Completion> out) noexcept override;
  int wait(std::span<Completion> out, Deadline deadline) noexcept override;
  IbvCompletionQueue& rail(std::size_t r) const noexcept { return *cqs_[r]; }
  // Takes what rail r holds now into the pending completions (a connection
  // whose peer moved must count what the old rail delivered first).
  void drain(std::size_t r) noexcept;
  void push_pending(const Completion& c) noexcept {
    if (pending_.size() < pending_.capacity()) pending_.push_back(c);
  }

 private:
  int poll_rail(std::size_t r, std::span<Completion> out) noexcept;

  RailDevice& dev_;
  std::array<std::unique_ptr<IbvCompletionQueue>, kMaxRails> cqs_;
  std::vector<Completion> pending_;  // capacity reserved: never grows on the data path
  std::size_t pending_head_ = 0;
  std::size_t first_ = 0;  // rail polled first, alternating
  bool draining_ = false;  // drain() does not nest (a drain meeting another move)
  // poll() reads the devices' async events (a port going down) every so
  // many empty polls, so a rank that only polls still hears them.
  std::uint32_t empty_polls_ = 0;
};

class RailEndpoint final : public Endpoint {
 public:
  RailEndpoint(RailDevice& dev, RailCompletionQueue& cq, int peer, const EndpointOptions& opts);
  ~RailEndpoint() override { dev_.detach(this); }
  RailEndpoint(const RailEndpoint&) = delete;
  RailEndpoint& operator=(const RailEndpoint&) = delete;
  // Whether `qp` is this connection's queue pair on rail r.
  bool owns(std::size_t r, const ibv_qp* qp) const noexcept { return qps_[r]->qp() == qp; }
  RailCompletionQueue& queue() const noexcept { return cq_; }
  std::vector<std::byte> address() const override;
  void connect(std::span<const std::byte> peer_address) override;
  Status post(std::span<const WorkRequest> requests) noexcept override;
  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override;

  // A work completion of this connection's queue pair on rail r, already
  // translated into `c`; false when the caller must not see it (a replay
  // dropped, a flush of a rail left behind, a request the caller did not
  // signal).
  bool on_completion(std::size_t r, const ibv_wc& wc) noexcept;
  // An async error on rail r's queue pair; false when no rail is left.
  bool on_fatal(std::size_t r) noexcept;
  // Rail r's port went down: a connection on it moves now (waiting for the
  // device to give up could take forever: rxe retries a carrier-down link
  // without end).
  void on_port_down(std::size_t r) noexcept;
  int rail() const noexcept override { return static_cast<int>(active_); }

 private:
  struct Logged {
    WorkRequest wr;         // as the caller posted it
    bool signaled = false;  // as we posted it: the caller's, or every kSignalEvery-th
  };
  bool fail_over(std::size_t from) noexcept;
  void top_up_receives(std::size_t r) noexcept;

  RailDevice& dev_;
  RailCompletionQueue& cq_;
  std::array<std::unique_ptr<IbvEndpoint>, kMaxRails> qps_;
  std::array<bool, kMaxRails> dead_{};
  std::size_t active_ = 0;     // the rail our requests go on
  std::size_t recv_rail_ = 0;  // the rail the peer's immediates came on last
  bool moved_ = false;
  // Requests posted and not yet completed, oldest first (a ring of the send
  // depth): what a move redoes.
  std::vector<Logged> log_;
  std::uint64_t log_head_ = 0, log_tail_ = 0;
  std::vector<WorkRequest> scratch_;  // one post()'s requests, as we sign them
  std::uint32_t since_signaled_ = 0;
  // Messages (write_with_imm and send: what consumes a receive) we sent that
  // the peer acknowledged, and the peer's we handed to the caller.
  std::uint64_t acked_messages_ = 0;
  std::uint64_t received_messages_ = 0;
  std::uint64_t replays_to_drop_ = 0;
  std::uint32_t caller_recvs_ = 0;  // receives the caller has outstanding
  std::array<std::uint32_t, kMaxRails> rail_recvs_{};
  // [0, 8): the peer's count of acknowledged immediates when it moved;
  // [8, 16): ours, the source of the write that tells it.
  std::unique_ptr<MemoryRegion> word_;
  RemoteBuffer peer_word_{};
};

}  // namespace tw::verbs::detail
