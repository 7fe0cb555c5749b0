// The ibverbs backend's classes: rdma-core RC queue pairs (internal to
// verbs/). Every verbs step is visible in the implementations, in the order
// rc_pingpong takes them: open, PD, CQ with a completion channel, QP, INIT,
// exchange addresses, RTR, RTS, post, poll (ibverbs_device.cpp,
// ibverbs_completion_queue.cpp, ibverbs_endpoint.cpp).
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "ibverbs_handles.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/probe.hpp"

namespace tw::verbs::detail {

inline constexpr std::uint32_t kAddressMagic = 0x54574942;  // "TWIB"
// Marks completions of work requests we signaled only to free send-queue
// slots (selective signaling); the caller never sees them.
inline constexpr std::uint64_t kInternalWrId = ~std::uint64_t{0};
// Requested inline size: enough for credits, barrier flags and routing
// records (64 B); rxe and mlx5 give at least this, others are asked for less.
inline constexpr std::uint32_t kInlineRequest = 256;
// Local ACK timeout 4.096 us * 2^14 = 67 ms, 7 retries: a dead peer shows up
// as IBV_WC_RETRY_EXC_ERR after about half a second, well inside any deadline.
inline constexpr std::uint8_t kAckTimeout = 14;
inline constexpr std::uint8_t kRetryCount = 7;
inline constexpr std::uint8_t kRnrRetryInfinite = 7;
// 12 = 0.64 ms RNR NAK delay: receives are pre-posted, so RNR is rare.
inline constexpr std::uint8_t kMinRnrTimer = 12;

inline std::uint32_t mtu_bytes(ibv_mtu m) {
  switch (m) {
    case IBV_MTU_256:
      return 256;
    case IBV_MTU_512:
      return 512;
    case IBV_MTU_1024:
      return 1024;
    case IBV_MTU_2048:
      return 2048;
    case IBV_MTU_4096:
      return 4096;
  }
  return 0;
}

inline Status status_from_wc(ibv_wc_status s) {
  switch (s) {
    case IBV_WC_SUCCESS:
      return Status::ok;
    case IBV_WC_REM_ACCESS_ERR:
      return Status::bad_key;
    case IBV_WC_RETRY_EXC_ERR:
    case IBV_WC_RNR_RETRY_EXC_ERR:
      return Status::peer_lost;
    case IBV_WC_WR_FLUSH_ERR:
      return Status::flushed;
    case IBV_WC_LOC_LEN_ERR:
    case IBV_WC_REM_INV_REQ_ERR:
      return Status::too_large;
    case IBV_WC_REM_OP_ERR:
      return Status::remote_error;
    default:
      return Status::error;
  }
}

inline Opcode opcode_from_wc(ibv_wc_opcode op) {
  switch (op) {
    case IBV_WC_RDMA_WRITE:
      return Opcode::write;
    case IBV_WC_SEND:
      return Opcode::send;
    case IBV_WC_RECV:
      return Opcode::recv;
    case IBV_WC_RECV_RDMA_WITH_IMM:
      return Opcode::recv_rdma_with_imm;
    default:
      return Opcode::error;
  }
}

// A work completion as the caller sees it, for the endpoint of rank `peer`.
inline Completion completion_from_wc(const ibv_wc& w, int peer) noexcept {
  Completion c;
  c.wr_id = w.wr_id == kInternalWrId ? 0 : w.wr_id;
  c.byte_len = w.byte_len;
  c.has_imm = (w.wc_flags & IBV_WC_WITH_IMM) != 0;
  c.imm = c.has_imm ? ntohl(w.imm_data) : 0;
  c.peer = peer;
  c.opcode = w.status == IBV_WC_SUCCESS ? opcode_from_wc(w.opcode) : Opcode::error;
  c.status = status_from_wc(w.status);
  c.detail = w.status;
  c.detail_kind = w.status == IBV_WC_SUCCESS ? DetailKind::none : DetailKind::verbs_wc_status;
  return c;
}

// A connection-level error from an async event (no work request): what a
// queue pair's fatal event or a port gone with no rail left reports.
inline Completion async_error(int peer, Status status, int event) noexcept {
  Completion c;
  c.peer = peer;
  c.opcode = Opcode::error;
  c.status = status;
  c.detail = event;
  c.detail_kind = DetailKind::verbs_async_event;
  return c;
}

inline std::string gid_text(const ibv_gid& g) {
  char buf[INET6_ADDRSTRLEN] = {};
  inet_ntop(AF_INET6, g.raw, buf, sizeof(buf));
  return buf;
}

inline bool is_ipv4_mapped(const ibv_gid& g) {
  static constexpr std::uint8_t kPrefix[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff};
  return std::memcmp(g.raw, kPrefix, sizeof(kPrefix)) == 0;
}

// Wire format of an endpoint address (exchanged through the bootstrap).
struct IbvAddress {
  std::uint32_t magic;
  std::uint32_t qpn;
  std::uint32_t psn;  // 24 bits used
  std::uint16_t lid;
  std::uint8_t mtu;        // ibv_mtu enum of the sender's port
  std::uint8_t is_global;  // 1: use the GID (RoCE), 0: LID routing (InfiniBand)
  std::uint8_t gid[16];
  std::int32_t rank;
  std::uint32_t pad;
};
static_assert(sizeof(IbvAddress) == 40);

class IbvDevice;
class IbvEndpoint;
class RailEndpoint;

// Zeroed anonymous pages for a region the device owns (at least one page's
// worth of address space, for a region of 0 bytes), handed to `make`, which
// registers them and takes them over; unmapped again if it throws.
template <typename Make>
std::unique_ptr<MemoryRegion> with_fresh_pages(std::size_t bytes, Make&& make) {
  const std::size_t len = std::max<std::size_t>(bytes, 1);
  void* p = mmap(nullptr, len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED)
    throw_errno("mmap", errno, "(" + std::to_string(bytes) + " bytes for a memory region)");
  try {
    return make(static_cast<std::byte*>(p), len);
  } catch (...) {
    munmap(p, len);
    throw;
  }
}

class IbvMemoryRegion final : public MemoryRegion {
 public:
  IbvMemoryRegion(std::byte* data, std::size_t size, MrHandle mr, bool owns_pages, int owner)
      : MemoryRegion(data, size, mr->lkey), mr_(std::move(mr)), owns_(owns_pages), owner_(owner) {}
  ~IbvMemoryRegion() override {
    mr_.reset();  // deregister before the pages go away
    if (owns_) munmap(data(), std::max<std::size_t>(size(), 1));
  }
  RemoteBuffer remote() const override {
    return RemoteBuffer{reinterpret_cast<std::uint64_t>(data()), size(), mr_->rkey, owner_, 0, 0};
  }

 private:
  MrHandle mr_;
  bool owns_;
  int owner_;
};

class IbvCompletionQueue final : public CompletionQueue {
 public:
  IbvCompletionQueue(IbvDevice& dev, int depth);
  // ibv_destroy_cq blocks until every event taken from the channel has been
  // acknowledged, and acks are batched: flush them first.
  ~IbvCompletionQueue() override {
    if (unacked_events_ > 0) ibv_ack_cq_events(cq_.get(), unacked_events_);
  }
  IbvCompletionQueue(const IbvCompletionQueue&) = delete;
  IbvCompletionQueue& operator=(const IbvCompletionQueue&) = delete;
  int poll(std::span<Completion> out) noexcept override;
  int wait(std::span<Completion> out, Deadline deadline) noexcept override;
  ibv_cq* cq() const noexcept { return cq_.get(); }
  void attach(std::uint32_t qpn, IbvEndpoint* ep) { endpoints_[qpn] = ep; }
  void detach(std::uint32_t qpn) noexcept { endpoints_.erase(qpn); }
  const std::unordered_map<std::uint32_t, IbvEndpoint*>& endpoints() const noexcept {
    return endpoints_;
  }
  IbvEndpoint* endpoint_for(std::uint32_t qpn) const noexcept {
    auto it = endpoints_.find(qpn);
    return it == endpoints_.end() ? nullptr : it->second;
  }
  // For a queue of several rails (ibverbs_rails.cpp), which blocks on every
  // rail's channel at once: the channel's descriptor, and taking one event.
  int channel_fd() const noexcept { return channel_->fd; }
  void take_event() noexcept;

 private:
  void drain_async_events() noexcept;

  IbvDevice& dev_;
  CompChannelHandle channel_;
  CqHandle cq_;
  std::unordered_map<std::uint32_t, IbvEndpoint*> endpoints_;
  std::vector<Completion> pending_;  // connection errors from async events; capacity reserved
  unsigned unacked_events_ = 0;
};

class IbvDevice final : public Device {
 public:
  IbvDevice(const Uri& uri, DeviceOptions opts);
  Transport transport() const noexcept override { return Transport::ibverbs; }
  std::string name() const override {
    return "ibverbs:" + std::string(ibv_get_device_name(context_->device)) + ":" +
           std::to_string(port_) + ":" + std::to_string(gid_index_);
  }
  std::string describe() const override {
    return name() + " (" +
           (is_ethernet() ? "RoCE v2, GID " + gid_text(gid_)
                          : "InfiniBand, LID " + std::to_string(port_attr_.lid)) +
           ", active MTU " + std::to_string(mtu_bytes(port_attr_.active_mtu)) + ")";
  }
  DeviceLimits limits() const noexcept override {
    return DeviceLimits{port_attr_.max_msg_sz, kInlineRequest, mtu_bytes(port_attr_.active_mtu)};
  }
  std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) override {
    return allocate_with(bytes, kRemoteWrite);
  }
  std::unique_ptr<MemoryRegion> allocate_local(std::size_t bytes) override {
    return allocate_with(bytes, IBV_ACCESS_LOCAL_WRITE);
  }
  std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) override {
    return std::make_unique<IbvMemoryRegion>(static_cast<std::byte*>(data), bytes,
                                             reg(data, std::max<std::size_t>(bytes, 1)), false,
                                             rank());
  }
  std::unique_ptr<CompletionQueue> create_completion_queue(int depth) override {
    return std::make_unique<IbvCompletionQueue>(*this, depth);
  }
  std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                            const EndpointOptions& opts) override;

  ibv_context* context() const noexcept { return context_.get(); }
  ibv_pd* pd() const noexcept { return pd_.get(); }
  const ibv_port_attr& port_attr() const noexcept { return port_attr_; }
  std::uint8_t port() const noexcept { return port_; }
  int gid_index() const noexcept { return gid_index_; }
  const ibv_gid& gid() const noexcept { return gid_; }
  bool is_ethernet() const noexcept { return port_attr_.link_layer == IBV_LINK_LAYER_ETHERNET; }

 private:
  // No remote read: tilewire only writes into peers (rings, credit words,
  // barrier tables), so no key it hands out lets a peer read this memory.
  static constexpr int kRemoteWrite = IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE;

 public:
  MrHandle reg(void* p, std::size_t len, int access = kRemoteWrite) {
    MrHandle mr(ibv_reg_mr(pd_.get(), p, len, access));
    if (!mr)
      throw_errno("ibv_reg_mr", errno, "on " + name() + " (" + std::to_string(len) + " bytes)");
    return mr;
  }

 private:
  std::unique_ptr<MemoryRegion> allocate_with(std::size_t bytes, int access) {
    return with_fresh_pages(bytes, [&](std::byte* p, std::size_t len) {
      return std::make_unique<IbvMemoryRegion>(p, bytes, reg(p, len, access), true, rank());
    });
  }
  void choose_gid(const Uri& uri);

  ContextHandle context_;
  PdHandle pd_;
  ibv_device_attr device_attr_{};
  ibv_port_attr port_attr_{};
  std::uint8_t port_ = 1;
  int gid_index_ = 0;
  ibv_gid gid_{};
};

class IbvEndpoint final : public Endpoint {
 public:
  // `rail`: which of a two-rail device's keys this queue pair uses (0 alone).
  IbvEndpoint(IbvDevice& dev, IbvCompletionQueue& cq, int peer, const EndpointOptions& opts,
              std::uint8_t rail = 0);
  ~IbvEndpoint() override { cq_.detach(qp_->qp_num); }
  std::vector<std::byte> address() const override;
  void connect(std::span<const std::byte> peer_address) override;
  Status post(std::span<const WorkRequest> requests) noexcept override;
  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override;
  // A send-side completion (ours or internal) retired its batch of slots.
  // The two-rail connection this queue pair is one rail of, if any.
  void set_owner(RailEndpoint* owner) noexcept { owner_ = owner; }
  RailEndpoint* owner() const noexcept { return owner_; }
  ibv_qp* qp() const noexcept { return qp_.get(); }
  // Moves the queue pair to the error state: what it holds is flushed and
  // the device stops retrying it (rxe retries a carrier-down link forever).
  void force_error() noexcept {
    ibv_qp_attr attr{};
    attr.qp_state = IBV_QPS_ERR;
    (void)ibv_modify_qp(qp_.get(), &attr, IBV_QP_STATE);
  }
  void on_send_completion() noexcept {
    if (signaled_head_ == signaled_tail_) return;
    outstanding_ -= batches_[signaled_head_++ % batches_.size()];
  }

 private:
  std::string where() const {
    return "on " + dev_.name() + " for peer rank " + std::to_string(peer());
  }
  void modify(ibv_qp_attr& attr, int mask, const char* step, const char* hint = "");
  Status post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                    std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
                    bool signaled) noexcept override;
  inline Status post_single(const WorkRequest& wr) noexcept;  // length <= max_message_
  inline void fill(ibv_send_wr& s, ibv_sge& g, const WorkRequest& wr, std::size_t done,
                   std::size_t len, bool last, std::uint32_t& since) const noexcept;
  inline void account(const ibv_send_wr& s) noexcept;

  IbvDevice& dev_;
  IbvCompletionQueue& cq_;
  RailEndpoint* owner_ = nullptr;
  std::uint8_t rail_;
  QpHandle qp_;
  std::uint32_t psn_;
  std::uint32_t send_depth_;
  std::uint32_t max_inline_ = 0;
  std::size_t max_message_;
  // Selective signaling: each signaled work request retires the slots of the
  // unsignaled ones posted before it; batches_ remembers how many.
  std::uint32_t outstanding_ = 0;
  std::uint32_t since_signaled_ = 0;
  std::vector<std::uint32_t> batches_;
  std::uint64_t signaled_head_ = 0;
  std::uint64_t signaled_tail_ = 0;
  // One chain for a whole post() (send_depth_ entries, sized at setup), so a
  // batch reaches ibv_post_send in one call.
  std::vector<ibv_send_wr> chain_;
  std::vector<ibv_sge> sges_;
};

}  // namespace tw::verbs::detail
