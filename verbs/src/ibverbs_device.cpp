// The ibverbs backend: rdma-core RC queue pairs. Every verbs step is visible
// here, in the order rc_pingpong takes them: open, PD, CQ with a completion
// channel, QP, INIT, exchange addresses, RTR, RTS, post, poll.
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

#include "backends.hpp"
#include "ibverbs_handles.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/probe.hpp"

namespace tw::verbs::detail {
namespace {

constexpr std::uint32_t kAddressMagic = 0x54574942;  // "TWIB"
// Marks completions of work requests we signaled only to free send-queue
// slots (selective signaling); the caller never sees them.
constexpr std::uint64_t kInternalWrId = ~std::uint64_t{0};
// Requested inline size: enough for credits, barrier flags and routing
// records (64 B); rxe and mlx5 give at least this, others are asked for less.
constexpr std::uint32_t kInlineRequest = 256;
// Local ACK timeout 4.096 us * 2^14 = 67 ms, 7 retries: a dead peer shows up
// as IBV_WC_RETRY_EXC_ERR after about half a second, well inside any deadline.
constexpr std::uint8_t kAckTimeout = 14;
constexpr std::uint8_t kRetryCount = 7;
constexpr std::uint8_t kRnrRetryInfinite = 7;
// 12 = 0.64 ms RNR NAK delay: receives are pre-posted, so RNR is rare.
constexpr std::uint8_t kMinRnrTimer = 12;
constexpr int kMaxPostChain = 32;

std::uint32_t mtu_bytes(ibv_mtu m) {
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

Status status_from_wc(ibv_wc_status s) {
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

Opcode opcode_from_wc(ibv_wc_opcode op) {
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

std::string gid_text(const ibv_gid& g) {
  char buf[INET6_ADDRSTRLEN] = {};
  inet_ntop(AF_INET6, g.raw, buf, sizeof(buf));
  return buf;
}

bool is_ipv4_mapped(const ibv_gid& g) {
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

class IbvMemoryRegion final : public MemoryRegion {
 public:
  IbvMemoryRegion(std::byte* data, std::size_t size, MrHandle mr, bool owns_pages, int owner)
      : MemoryRegion(data, size, mr->lkey), mr_(std::move(mr)), owns_(owns_pages), owner_(owner) {}
  ~IbvMemoryRegion() override {
    mr_.reset();  // deregister before the pages go away
    if (owns_) munmap(data(), std::max<std::size_t>(size(), 1));
  }
  RemoteBuffer remote() const override {
    return RemoteBuffer{reinterpret_cast<std::uint64_t>(data()), size(), mr_->rkey, owner_};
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
    const std::size_t len = std::max<std::size_t>(bytes, 1);
    void* p = mmap(nullptr, len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED)
      throw_errno("mmap", errno, "(" + std::to_string(bytes) + " bytes for a memory region)");
    try {
      return std::make_unique<IbvMemoryRegion>(static_cast<std::byte*>(p), bytes, reg(p, len), true,
                                               rank());
    } catch (...) {
      munmap(p, len);
      throw;
    }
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
  MrHandle reg(void* p, std::size_t len) {
    MrHandle mr(
        ibv_reg_mr(pd_.get(), p, len,
                   IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE | IBV_ACCESS_REMOTE_READ));
    if (!mr)
      throw_errno("ibv_reg_mr", errno, "on " + name() + " (" + std::to_string(len) + " bytes)");
    return mr;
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
  IbvEndpoint(IbvDevice& dev, IbvCompletionQueue& cq, int peer, const EndpointOptions& opts);
  ~IbvEndpoint() override { cq_.detach(qp_->qp_num); }
  std::vector<std::byte> address() const override;
  void connect(std::span<const std::byte> peer_address) override;
  Status post(std::span<const WorkRequest> requests) noexcept override;
  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override;
  // A send-side completion (ours or internal) retired its batch of slots.
  void on_send_completion() noexcept {
    if (signaled_head_ == signaled_tail_) return;
    outstanding_ -= batches_[signaled_head_++ % batches_.size()];
  }

 private:
  std::string where() const {
    return "on " + dev_.name() + " for peer rank " + std::to_string(peer());
  }
  void modify(ibv_qp_attr& attr, int mask, const char* step, const char* hint = "");

  IbvDevice& dev_;
  IbvCompletionQueue& cq_;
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
};

// ---- device ----------------------------------------------------------------

IbvDevice::IbvDevice(const Uri& uri, DeviceOptions opts)
    : Device(std::move(opts)), port_(uri.port) {
  int count = 0;
  errno = 0;
  DeviceList list(ibv_get_device_list(&count));
  if (!list) {
    throw Error("ibverbs: " + explain_device_list_error(errno));
  }
  ibv_device* chosen = nullptr;
  std::string names;
  for (int i = 0; i < count; ++i) {
    const char* n = ibv_get_device_name(list.get()[i]);
    names += (names.empty() ? "" : ", ") + std::string(n);
    if (chosen == nullptr && (uri.device.empty() || uri.device == n)) chosen = list.get()[i];
  }
  if (chosen == nullptr) {
    throw Error(count == 0
                    ? "ibverbs: no RDMA devices on this host (ibv_get_device_list returned none)"
                    : "ibverbs: no RDMA device named '" + uri.device + "'; devices here: " + names);
  }
  const std::string dev_name = ibv_get_device_name(chosen);
  context_.reset(ibv_open_device(chosen));
  if (!context_) throw_errno("ibv_open_device", errno, "(" + dev_name + ")");
  if (ibv_query_device(context_.get(), &device_attr_) != 0) {
    throw_errno("ibv_query_device", errno, "(" + dev_name + ")");
  }
  if (port_ < 1 || port_ > device_attr_.phys_port_cnt) {
    throw Error("ibverbs: " + dev_name + " has no port " + std::to_string(port_) + " (it has " +
                std::to_string(device_attr_.phys_port_cnt) + ")");
  }
  if (ibv_query_port(context_.get(), port_, &port_attr_) != 0) {
    throw_errno("ibv_query_port", errno, "(" + dev_name + " port " + std::to_string(port_) + ")");
  }
  if (port_attr_.state != IBV_PORT_ACTIVE) {
    throw Error("ibverbs: " + dev_name + " port " + std::to_string(port_) + " is " +
                ibv_port_state_str(port_attr_.state) + ", not ACTIVE (is its link up?)");
  }
  choose_gid(uri);
  pd_.reset(ibv_alloc_pd(context_.get()));
  if (!pd_) throw_errno("ibv_alloc_pd", errno, "on " + dev_name);
  // Async events are drained from wait(); the descriptor must not block it.
  const int fl = fcntl(context_->async_fd, F_GETFL);
  fcntl(context_->async_fd, F_SETFL, fl | O_NONBLOCK);
}

void IbvDevice::choose_gid(const Uri& uri) {
  const std::string dev_name = ibv_get_device_name(context_->device);
  if (!is_ethernet()) {  // InfiniBand: LID routing, GID 0 for completeness
    gid_index_ = uri.gid_index.value_or(0);
    ibv_query_gid(context_.get(), port_, gid_index_, &gid_);
    return;
  }
  auto roce_v2 = [&](int idx, ibv_gid_entry& e) {
    return ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(idx), &e, 0) == 0 &&
           e.gid_type == IBV_GID_TYPE_ROCE_V2;
  };
  ibv_gid_entry e{};
  if (uri.gid_index) {
    gid_index_ = *uri.gid_index;
    if (ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(gid_index_), &e, 0) !=
        0) {
      throw_errno("ibv_query_gid_ex", errno,
                  "(" + dev_name + " port " + std::to_string(port_) + " GID index " +
                      std::to_string(gid_index_) + ")");
    }
    std::memcpy(gid_.raw, e.gid.raw, sizeof(gid_.raw));
    return;
  }
  int fallback = -1;
  for (int i = 0; i < port_attr_.gid_tbl_len; ++i) {
    if (!roce_v2(i, e)) continue;
    ibv_gid g{};
    std::memcpy(g.raw, e.gid.raw, sizeof(g.raw));
    if (is_ipv4_mapped(g)) {  // IPv4-mapped: routable without IPv6 neighbour setup
      gid_index_ = i;
      gid_ = g;
      return;
    }
    if (fallback < 0) fallback = i;
  }
  if (fallback < 0) {
    throw Error(
        "ibverbs: " + dev_name + " port " + std::to_string(port_) +
        " has no RoCE v2 GID (does its netdev have an IP address?); name one with ibverbs:" +
        dev_name + ":" + std::to_string(port_) + ":<gid-index>");
  }
  gid_index_ = fallback;
  ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(fallback), &e, 0);
  std::memcpy(gid_.raw, e.gid.raw, sizeof(gid_.raw));
}

std::unique_ptr<Endpoint> IbvDevice::create_endpoint(CompletionQueue& cq, int peer,
                                                     const EndpointOptions& opts) {
  auto* icq = dynamic_cast<IbvCompletionQueue*>(&cq);
  if (icq == nullptr)
    throw Error("ibverbs create_endpoint: the completion queue is not from an ibverbs device");
  return std::make_unique<IbvEndpoint>(*this, *icq, peer, opts);
}

// ---- completion queue ------------------------------------------------------

IbvCompletionQueue::IbvCompletionQueue(IbvDevice& dev, int depth) : dev_(dev) {
  channel_.reset(ibv_create_comp_channel(dev.context()));
  if (!channel_) throw_errno("ibv_create_comp_channel", errno, "on " + dev.name());
  const int fl = fcntl(channel_->fd, F_GETFL);
  fcntl(channel_->fd, F_SETFL, fl | O_NONBLOCK);
  cq_.reset(ibv_create_cq(dev.context(), std::max(depth, 16), nullptr, channel_.get(), 0));
  if (!cq_)
    throw_errno("ibv_create_cq", errno,
                "on " + dev.name() + " (depth " + std::to_string(depth) + ")");
  pending_.reserve(64);
}

int IbvCompletionQueue::poll(std::span<Completion> out) noexcept {
  int n = 0;
  while (n < static_cast<int>(out.size()) && !pending_.empty()) {
    out[static_cast<std::size_t>(n++)] = pending_.back();
    pending_.pop_back();
  }
  ibv_wc wc[kMaxPostChain];
  while (n < static_cast<int>(out.size())) {
    const int want = std::min<int>(kMaxPostChain, static_cast<int>(out.size()) - n);
    const int got = ibv_poll_cq(cq_.get(), want, wc);
    if (got <= 0) break;
    for (int i = 0; i < got; ++i) {
      const ibv_wc& w = wc[i];
      auto it = endpoints_.find(w.qp_num);
      IbvEndpoint* ep = it == endpoints_.end() ? nullptr : it->second;
      if (ep != nullptr && w.status == IBV_WC_SUCCESS && (w.opcode & IBV_WC_RECV) == 0) {
        ep->on_send_completion();
      }
      if (w.wr_id == kInternalWrId && w.status == IBV_WC_SUCCESS) continue;
      Completion& c = out[static_cast<std::size_t>(n++)];
      c = Completion{};
      c.wr_id = w.wr_id == kInternalWrId ? 0 : w.wr_id;
      c.byte_len = w.byte_len;
      c.has_imm = (w.wc_flags & IBV_WC_WITH_IMM) != 0;
      c.imm = c.has_imm ? ntohl(w.imm_data) : 0;
      c.peer = ep != nullptr ? ep->peer() : -1;
      c.opcode = w.status == IBV_WC_SUCCESS ? opcode_from_wc(w.opcode) : Opcode::error;
      c.status = status_from_wc(w.status);
      c.detail = w.status;
      c.detail_kind = w.status == IBV_WC_SUCCESS ? DetailKind::none : DetailKind::verbs_wc_status;
    }
  }
  return n;
}

void IbvCompletionQueue::drain_async_events() noexcept {
  ibv_async_event ev{};
  while (ibv_get_async_event(dev_.context(), &ev) == 0) {
    const ibv_event_type type = ev.event_type;
    if (type == IBV_EVENT_QP_FATAL || type == IBV_EVENT_QP_REQ_ERR ||
        type == IBV_EVENT_QP_ACCESS_ERR) {
      auto it = endpoints_.find(ev.element.qp->qp_num);
      if (it != endpoints_.end() && pending_.size() < pending_.capacity()) {
        Completion c;
        c.peer = it->second->peer();
        c.opcode = Opcode::error;
        c.status = Status::remote_error;
        c.detail = type;
        c.detail_kind = DetailKind::verbs_async_event;
        pending_.push_back(c);
      }
    } else {
      std::fprintf(stderr, "tilewire: %s: async event: %s\n", dev_.name().c_str(),
                   ibv_event_type_str(type));
    }
    ibv_ack_async_event(&ev);
  }
}

int IbvCompletionQueue::wait(std::span<Completion> out, Deadline deadline) noexcept {
  if (const int n = spin(out); n > 0) return n;
  for (;;) {
    // Arm first, then poll once more: a completion that slipped in between
    // would otherwise never raise an event.
    if (ibv_req_notify_cq(cq_.get(), 0) != 0) return 0;
    if (const int n = poll(out); n > 0) return n;
    pollfd p[2] = {{channel_->fd, POLLIN, 0}, {dev_.context()->async_fd, POLLIN, 0}};
    const int timeout = deadline.poll_timeout_ms();
    const int r = ::poll(p, 2, timeout);
    if (r > 0 && (p[0].revents & POLLIN) != 0) {
      ibv_cq* ev_cq = nullptr;
      void* ev_ctx = nullptr;
      if (ibv_get_cq_event(channel_.get(), &ev_cq, &ev_ctx) == 0) {
        // Acks take a mutex inside rdma-core: batch them.
        if (++unacked_events_ >= 64) {
          ibv_ack_cq_events(cq_.get(), unacked_events_);
          unacked_events_ = 0;
        }
      }
    }
    if (r > 0 && (p[1].revents & POLLIN) != 0) drain_async_events();
    if (const int n = poll(out); n > 0) return n;
    if (timeout == 0 || deadline.expired()) return 0;
  }
}

// ---- endpoint --------------------------------------------------------------

IbvEndpoint::IbvEndpoint(IbvDevice& dev, IbvCompletionQueue& cq, int peer,
                         const EndpointOptions& opts)
    : Endpoint(peer),
      dev_(dev),
      cq_(cq),
      send_depth_(opts.send_depth),
      max_message_(dev.port_attr().max_msg_sz),
      batches_(opts.send_depth + 1) {
  ibv_qp_init_attr init{};
  init.send_cq = cq.cq();
  init.recv_cq = cq.cq();
  init.qp_type = IBV_QPT_RC;
  init.cap.max_send_wr = opts.send_depth;
  init.cap.max_recv_wr = opts.recv_depth;
  init.cap.max_send_sge = 1;
  init.cap.max_recv_sge = 1;
  for (std::uint32_t inl : {kInlineRequest, 64U, 0U}) {  // ask for less where the device refuses
    init.cap.max_inline_data = inl;
    qp_.reset(ibv_create_qp(dev.pd(), &init));
    if (qp_) break;
  }
  if (!qp_) throw_errno("ibv_create_qp", errno, where());
  max_inline_ = init.cap.max_inline_data;
  std::random_device rd;
  psn_ = rd() & 0xffffff;
  ibv_qp_attr attr{};
  attr.qp_state = IBV_QPS_INIT;
  attr.pkey_index = 0;
  attr.port_num = dev.port();
  attr.qp_access_flags = IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE | IBV_ACCESS_REMOTE_READ;
  modify(attr, IBV_QP_STATE | IBV_QP_PKEY_INDEX | IBV_QP_PORT | IBV_QP_ACCESS_FLAGS, "INIT");
  cq.attach(qp_->qp_num, this);
}

void IbvEndpoint::modify(ibv_qp_attr& attr, int mask, const char* step, const char* hint) {
  const int rc = ibv_modify_qp(qp_.get(), &attr, mask);
  if (rc != 0) {
    throw Error(std::string("ibv_modify_qp(") + step + ") failed " + where() + ": " +
                std::strerror(rc) + hint);
  }
}

std::vector<std::byte> IbvEndpoint::address() const {
  IbvAddress a{};
  a.magic = kAddressMagic;
  a.qpn = qp_->qp_num;
  a.psn = psn_;
  a.lid = dev_.port_attr().lid;
  a.mtu = static_cast<std::uint8_t>(dev_.port_attr().active_mtu);
  a.is_global = dev_.is_ethernet() ? 1 : 0;
  std::memcpy(a.gid, dev_.gid().raw, sizeof(a.gid));
  a.rank = dev_.rank();
  std::vector<std::byte> out(sizeof(a));
  std::memcpy(out.data(), &a, sizeof(a));
  return out;
}

void IbvEndpoint::connect(std::span<const std::byte> peer_address) {
  IbvAddress a{};
  if (peer_address.size() != sizeof(a)) {
    throw Error("ibverbs connect " + where() + ": address of " +
                std::to_string(peer_address.size()) +
                " bytes is not an ibverbs endpoint address (is the peer on another transport?)");
  }
  std::memcpy(&a, peer_address.data(), sizeof(a));
  if (a.magic != kAddressMagic)
    throw Error("ibverbs connect " + where() + ": not an ibverbs endpoint address");
  ibv_qp_attr attr{};
  attr.qp_state = IBV_QPS_RTR;
  // The path MTU is the smaller of the two ports' active MTUs, never a constant.
  attr.path_mtu = std::min(dev_.port_attr().active_mtu, static_cast<ibv_mtu>(a.mtu));
  attr.dest_qp_num = a.qpn;
  attr.rq_psn = a.psn;
  attr.max_dest_rd_atomic = 1;
  attr.min_rnr_timer = kMinRnrTimer;
  attr.ah_attr.dlid = a.lid;
  attr.ah_attr.sl = 0;
  attr.ah_attr.src_path_bits = 0;
  attr.ah_attr.port_num = dev_.port();
  if (a.is_global != 0) {
    attr.ah_attr.is_global = 1;
    std::memcpy(attr.ah_attr.grh.dgid.raw, a.gid, sizeof(a.gid));
    attr.ah_attr.grh.sgid_index = static_cast<std::uint8_t>(dev_.gid_index());
    attr.ah_attr.grh.hop_limit = 64;
  }
  const std::string hint = dev_.is_ethernet()
                               ? " (is GID index " + std::to_string(dev_.gid_index()) +
                                     " a RoCE v2 GID reachable from the peer's GID " +
                                     [&] {
                                       ibv_gid g{};
                                       std::memcpy(g.raw, a.gid, 16);
                                       return gid_text(g);
                                     }() +
                                     "?)"
                               : "";
  modify(attr,
         IBV_QP_STATE | IBV_QP_AV | IBV_QP_PATH_MTU | IBV_QP_DEST_QPN | IBV_QP_RQ_PSN |
             IBV_QP_MAX_DEST_RD_ATOMIC | IBV_QP_MIN_RNR_TIMER,
         "RTR", hint.c_str());
  ibv_qp_attr rts{};
  rts.qp_state = IBV_QPS_RTS;
  rts.timeout = kAckTimeout;
  rts.retry_cnt = kRetryCount;
  rts.rnr_retry = kRnrRetryInfinite;
  rts.sq_psn = psn_;
  rts.max_rd_atomic = 1;
  modify(rts,
         IBV_QP_STATE | IBV_QP_TIMEOUT | IBV_QP_RETRY_CNT | IBV_QP_RNR_RETRY | IBV_QP_SQ_PSN |
             IBV_QP_MAX_QP_RD_ATOMIC,
         "RTS");
}

Status IbvEndpoint::post(std::span<const WorkRequest> requests) noexcept {
  // Count the send-queue slots first: a batch is posted whole or not at all.
  std::uint32_t slots = 0;
  for (const WorkRequest& wr : requests) {
    if (const Status st = check_bounds(wr); st != Status::ok) return st;
    const std::size_t chunks =
        wr.length <= max_message_ ? 1 : (wr.length + max_message_ - 1) / max_message_;
    slots += static_cast<std::uint32_t>(chunks);
  }
  if (outstanding_ + slots > send_depth_) return Status::busy;

  ibv_send_wr wrs[kMaxPostChain];
  ibv_sge sges[kMaxPostChain];
  int used = 0;
  auto flush = [&]() -> Status {
    if (used == 0) return Status::ok;
    wrs[used - 1].next = nullptr;
    ibv_send_wr* bad = nullptr;
    const int rc = ibv_post_send(qp_.get(), wrs, &bad);
    used = 0;
    return rc == 0 ? Status::ok : (rc == ENOMEM ? Status::busy : Status::error);
  };
  for (const WorkRequest& wr : requests) {
    std::size_t done = 0;
    do {
      const std::size_t len = std::min(wr.length - done, max_message_);
      const bool last = done + len == wr.length;
      ibv_send_wr& s = wrs[used];
      ibv_sge& g = sges[used];
      s = ibv_send_wr{};
      s.next = &wrs[used + 1];
      s.wr_id = wr.wr_id;
      if (len > 0) {
        g.addr = reinterpret_cast<std::uint64_t>(wr.src->data() + wr.src_offset + done);
        g.length = static_cast<std::uint32_t>(len);
        g.lkey = wr.src->lkey();
        s.sg_list = &g;
        s.num_sge = 1;
      }
      if (wr.op == WorkOp::send) {
        s.opcode = IBV_WR_SEND;
      } else {
        s.opcode = last && wr.op == WorkOp::write_with_imm ? IBV_WR_RDMA_WRITE_WITH_IMM
                                                           : IBV_WR_RDMA_WRITE;
        s.wr.rdma.remote_addr = wr.dst.addr + wr.dst_offset + done;
        s.wr.rdma.rkey = wr.dst.rkey;
      }
      if (last && wr.op != WorkOp::write) s.imm_data = htonl(wr.imm);
      if (len > 0 && len <= max_inline_) s.send_flags |= IBV_SEND_INLINE;
      bool signaled = last && wr.signaled;
      ++since_signaled_;
      if (!signaled && since_signaled_ >= send_depth_ / 2) {
        signaled = true;  // retire the unsignaled run before the queue fills
        s.wr_id = kInternalWrId;
      }
      if (signaled) {
        s.send_flags |= IBV_SEND_SIGNALED;
        batches_[signaled_tail_++ % batches_.size()] = since_signaled_;
        since_signaled_ = 0;
      }
      ++outstanding_;
      ++used;
      done += len;
      if (used == kMaxPostChain) {
        if (const Status st = flush(); st != Status::ok) return st;
      }
    } while (done < wr.length);
  }
  return flush();
}

Status IbvEndpoint::post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                              std::size_t length) noexcept {
  ibv_recv_wr r{};
  ibv_sge g{};
  r.wr_id = wr_id;
  if (length > 0) {
    if (buffer == nullptr || offset > buffer->size() || length > buffer->size() - offset) {
      return Status::out_of_range;
    }
    g.addr = reinterpret_cast<std::uint64_t>(buffer->data() + offset);
    g.length = static_cast<std::uint32_t>(length);
    g.lkey = buffer->lkey();
    r.sg_list = &g;
    r.num_sge = 1;
  }
  ibv_recv_wr* bad = nullptr;
  const int rc = ibv_post_recv(qp_.get(), &r, &bad);
  return rc == 0 ? Status::ok : (rc == ENOMEM ? Status::busy : Status::error);
}

}  // namespace

std::unique_ptr<Device> open_ibverbs_device(const Uri& uri, const DeviceOptions& options) {
  return std::make_unique<IbvDevice>(uri, options);
}

}  // namespace tw::verbs::detail
