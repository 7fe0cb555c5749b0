// Two rails: the device, its completion queue and its connections, and how a
// connection moves to the other rail (ibverbs_rails.hpp says why this way).
#include "ibverbs_rails.hpp"

#include "backends.hpp"

namespace tw::verbs::detail {
namespace {

constexpr std::uint32_t kRailAddressMagic = 0x5457524c;  // "TWRL"

// Wire format of a two-rail endpoint address: this header, then one
// IbvAddress per rail.
struct RailAddress {
  std::uint32_t magic;
  std::uint8_t rails;
  std::uint8_t up;  // bit r: rail r's port was up when the address was made
  std::uint16_t pad;
  RemoteBuffer word;  // where the peer writes its count when it moves
};
static_assert(sizeof(RailAddress) == 40);

bool is_message(const WorkRequest& wr) noexcept {
  return wr.op != WorkOp::write;
}

// How often we sign requests the caller did not: bounds the log a move
// redoes and the completions the caller's queue holds for us.
constexpr std::uint32_t kSignalEvery = 16;

// Errors of the path (a link down, a port gone, retries spent, the queue pair
// flushed after one), which another rail can cure; a bad key or length is
// the caller's and follows the connection to any rail.
bool is_path_failure(ibv_wc_status s) noexcept {
  switch (s) {
    case IBV_WC_RETRY_EXC_ERR:
    case IBV_WC_WR_FLUSH_ERR:
    case IBV_WC_LOC_QP_OP_ERR:
    case IBV_WC_FATAL_ERR:
    case IBV_WC_RESP_TIMEOUT_ERR:
    case IBV_WC_GENERAL_ERR:
      return true;
    default:
      return false;
  }
}

}  // namespace

// ---- memory ------------------------------------------------------------------

RailMemoryRegion::RailMemoryRegion(std::byte* data, std::size_t size,
                                   std::array<MrHandle, kMaxRails> mrs, bool owns_pages, int owner)
    : MemoryRegion(data, size, mrs[0]->lkey),
      mrs_(std::move(mrs)),
      owns_(owns_pages),
      owner_(owner) {
  set_rail_lkey(mrs_[1]->lkey);
}

RailMemoryRegion::~RailMemoryRegion() {
  for (auto& mr : mrs_)
    mr.reset();  // deregister before the pages go away
  if (owns_) munmap(data(), std::max<std::size_t>(size(), 1));
}

// ---- device ------------------------------------------------------------------

RailDevice::RailDevice(const Uri& uri, const DeviceOptions& opts) : Device(opts) {
  if (uri.more_rails.size() != 1) {
    throw Error("ibverbs: " + uri.to_string() + " names " +
                std::to_string(uri.more_rails.size() + 1) + " rails; two are supported");
  }
  Uri first = uri;
  first.more_rails.clear();
  rails_[0] = std::make_unique<IbvDevice>(first, opts);
  rails_[1] = std::make_unique<IbvDevice>(uri.more_rails[0], opts);
  if (rails_[0]->context()->device == rails_[1]->context()->device &&
      rails_[0]->port() == rails_[1]->port()) {
    throw Error("ibverbs: " + name() + ": both rails are the same port");
  }
}

std::string RailDevice::describe() const {
  return "two rails: " + rails_[0]->describe() + " + " + rails_[1]->describe();
}

DeviceLimits RailDevice::limits() const noexcept {
  const DeviceLimits a = rails_[0]->limits();
  const DeviceLimits b = rails_[1]->limits();
  return DeviceLimits{std::min(a.max_message, b.max_message), std::min(a.max_inline, b.max_inline),
                      std::min(a.mtu, b.mtu)};
}

std::array<MrHandle, kMaxRails> RailDevice::register_all(void* p, std::size_t len, int access) {
  std::array<MrHandle, kMaxRails> mrs;
  for (std::size_t r = 0; r < kMaxRails; ++r)
    mrs[r] = rails_[r]->reg(p, len, access);
  return mrs;
}

std::unique_ptr<MemoryRegion> RailDevice::allocate_with(std::size_t bytes, int access) {
  return with_fresh_pages(bytes, [&](std::byte* p, std::size_t len) {
    return std::make_unique<RailMemoryRegion>(p, bytes, register_all(p, len, access), true, rank());
  });
}

std::unique_ptr<MemoryRegion> RailDevice::register_memory(void* data, std::size_t bytes) {
  return std::make_unique<RailMemoryRegion>(
      static_cast<std::byte*>(data), bytes,
      register_all(data, std::max<std::size_t>(bytes, 1),
                   IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE),
      false, rank());
}

std::unique_ptr<CompletionQueue> RailDevice::create_completion_queue(int depth) {
  return std::make_unique<RailCompletionQueue>(*this, depth);
}

std::unique_ptr<Endpoint> RailDevice::create_endpoint(CompletionQueue& cq, int peer,
                                                      const EndpointOptions& opts) {
  auto* rcq = dynamic_cast<RailCompletionQueue*>(&cq);
  if (rcq == nullptr) {
    throw Error("ibverbs create_endpoint: the completion queue is not from the two-rail device " +
                name());
  }
  return std::make_unique<RailEndpoint>(*this, *rcq, peer, opts);
}

void RailDevice::detach(RailEndpoint* ep) noexcept {
  std::erase(endpoints_, ep);
}

void RailDevice::drain_async_events(std::size_t r) noexcept {
  ibv_async_event ev{};
  while (ibv_get_async_event(rails_[r]->context(), &ev) == 0) {
    const ibv_event_type type = ev.event_type;
    if (type == IBV_EVENT_QP_FATAL || type == IBV_EVENT_QP_REQ_ERR ||
        type == IBV_EVENT_QP_ACCESS_ERR) {
      for (RailEndpoint* ep : endpoints_) {
        if (!ep->owns(r, ev.element.qp) || ep->on_fatal(r)) continue;
        ep->queue().push_pending(async_error(ep->peer(), Status::remote_error, type));
      }
    } else {
      if (type == IBV_EVENT_PORT_ACTIVE) up_[r] = true;
      std::fprintf(stderr, "tilewire: %s: async event: %s\n", rails_[r]->name().c_str(),
                   ibv_event_type_str(type));
      if (type == IBV_EVENT_PORT_ERR) {
        up_[r] = false;
        for (RailEndpoint* ep : endpoints_)
          ep->on_port_down(r);
      }
    }
    ibv_ack_async_event(&ev);
  }
}

std::unique_ptr<Device> open_rail_device(const Uri& uri, const DeviceOptions& options) {
  return std::make_unique<RailDevice>(uri, options);
}

// ---- completion queue ----------------------------------------------------------

RailCompletionQueue::RailCompletionQueue(RailDevice& dev, int depth) : dev_(dev) {
  for (std::size_t r = 0; r < kMaxRails; ++r)
    cqs_[r] = std::make_unique<IbvCompletionQueue>(dev.rail(r), depth);
  // A drained rail holds at most its queue's depth.
  pending_.reserve(static_cast<std::size_t>(std::max(depth, 16)) * kMaxRails + 64);
}

int RailCompletionQueue::poll_rail(std::size_t r, std::span<Completion> out) noexcept {
  constexpr int kBatch = 32;
  ibv_wc wc[kBatch];
  int n = 0;
  while (n < static_cast<int>(out.size())) {
    const int want = std::min<int>(kBatch, static_cast<int>(out.size()) - n);
    const int got = ibv_poll_cq(cqs_[r]->cq(), want, wc);
    if (got <= 0) break;
    for (int i = 0; i < got; ++i) {
      const ibv_wc& w = wc[i];
      IbvEndpoint* ep = cqs_[r]->endpoint_for(w.qp_num);
      if (ep != nullptr && w.status == IBV_WC_SUCCESS && (w.opcode & IBV_WC_RECV) == 0) {
        ep->on_send_completion();
      }
      if (w.wr_id == kInternalWrId && w.status == IBV_WC_SUCCESS) continue;
      RailEndpoint* owner = ep != nullptr ? ep->owner() : nullptr;
      if (owner != nullptr && !owner->on_completion(r, w)) continue;
      out[static_cast<std::size_t>(n++)] = completion_from_wc(w, ep != nullptr ? ep->peer() : -1);
    }
  }
  return n;
}

void RailCompletionQueue::drain(std::size_t r) noexcept {
  if (draining_) return;
  draining_ = true;
  Completion batch[32];
  for (;;) {
    const int n = poll_rail(r, batch);
    for (int i = 0; i < n; ++i)
      push_pending(batch[i]);
    if (n < static_cast<int>(std::size(batch))) break;
  }
  draining_ = false;
}

int RailCompletionQueue::poll(std::span<Completion> out) noexcept {
  int n = 0;
  while (n < static_cast<int>(out.size()) && pending_head_ < pending_.size())
    out[static_cast<std::size_t>(n++)] = pending_[pending_head_++];
  if (pending_head_ == pending_.size()) {
    pending_.clear();
    pending_head_ = 0;
  }
  first_ = 1 - first_;
  for (std::size_t k = 0; k < kMaxRails && n < static_cast<int>(out.size()); ++k)
    n += poll_rail((first_ + k) % kMaxRails, out.subspan(static_cast<std::size_t>(n)));
  if (n == 0 && ++empty_polls_ % 4096 == 0) {
    for (std::size_t r = 0; r < kMaxRails; ++r)
      dev_.drain_async_events(r);
  }
  return n;
}

int RailCompletionQueue::wait(std::span<Completion> out, Deadline deadline) noexcept {
  if (const int n = spin(out); n > 0) return n;
  for (;;) {
    // Arm first, then poll once more: a completion that slipped in between
    // would otherwise never raise an event.
    for (const auto& cq : cqs_)
      if (ibv_req_notify_cq(cq->cq(), 0) != 0) return 0;
    if (const int n = poll(out); n > 0) return n;
    pollfd p[2 * kMaxRails];
    for (std::size_t r = 0; r < kMaxRails; ++r) {
      p[r] = {cqs_[r]->channel_fd(), POLLIN, 0};
      p[kMaxRails + r] = {dev_.rail(r).context()->async_fd, POLLIN, 0};
    }
    const int timeout = deadline.poll_timeout_ms();
    const int got = ::poll(p, 2 * kMaxRails, timeout);
    for (std::size_t r = 0; got > 0 && r < kMaxRails; ++r) {
      if ((p[r].revents & POLLIN) != 0) cqs_[r]->take_event();
      if ((p[kMaxRails + r].revents & POLLIN) != 0) dev_.drain_async_events(r);
    }
    if (const int n = poll(out); n > 0) return n;
    if (timeout == 0 || deadline.expired()) return 0;
  }
}

// ---- connection ----------------------------------------------------------------

RailEndpoint::RailEndpoint(RailDevice& dev, RailCompletionQueue& cq, int peer,
                           const EndpointOptions& opts)
    : Endpoint(peer), dev_(dev), cq_(cq), log_(opts.send_depth), scratch_(opts.send_depth) {
  // Each rail's queue pair takes one request more than the log holds: on a
  // move, the count note goes ahead of a log that may be full.
  EndpointOptions rail_opts = opts;
  rail_opts.send_depth = opts.send_depth + 1;
  for (std::size_t r = 0; r < kMaxRails; ++r) {
    qps_[r] = std::make_unique<IbvEndpoint>(dev.rail(r), cq.rail(r), peer, rail_opts,
                                            static_cast<std::uint8_t>(r));
    qps_[r]->set_owner(this);
  }
  word_ = dev.allocate(2 * sizeof(std::uint64_t));
  dev.attach(this);
}

std::vector<std::byte> RailEndpoint::address() const {
  RailAddress h{};
  h.magic = kRailAddressMagic;
  h.rails = static_cast<std::uint8_t>(kMaxRails);
  for (std::size_t r = 0; r < kMaxRails; ++r)
    if (dev_.rail_up(r)) h.up |= static_cast<std::uint8_t>(1U << r);
  h.word = word_->remote().slice(0, sizeof(std::uint64_t));
  std::vector<std::byte> out(sizeof(h));
  std::memcpy(out.data(), &h, sizeof(h));
  for (const auto& qp : qps_) {
    const auto a = qp->address();
    out.insert(out.end(), a.begin(), a.end());
  }
  return out;
}

void RailEndpoint::connect(std::span<const std::byte> peer_address) {
  RailAddress h{};
  if (peer_address.size() >= sizeof(h)) std::memcpy(&h, peer_address.data(), sizeof(h));
  const std::size_t rail_bytes = peer_address.size() - std::min(peer_address.size(), sizeof(h));
  if (h.magic != kRailAddressMagic || h.rails != kMaxRails || rail_bytes % kMaxRails != 0) {
    throw Error("ibverbs connect on " + dev_.name() + " for peer rank " + std::to_string(peer()) +
                ": the peer's address is not a two-rail address (every rank must name two rails)");
  }
  const std::size_t each = rail_bytes / kMaxRails;
  for (std::size_t r = 0; r < kMaxRails; ++r)
    qps_[r]->connect(peer_address.subspan(sizeof(h) + r * each, each));
  peer_word_ = h.word;
  // Both ends choose alike: the pair's rail by its ranks (spreading a rank's
  // connections over both), or the other when either end saw it down.
  std::uint8_t up = h.up;
  for (std::size_t r = 0; r < kMaxRails; ++r)
    if (!dev_.rail_up(r)) up = static_cast<std::uint8_t>(up & ~(1U << r));
  const auto preferred = static_cast<std::size_t>(dev_.rank() + peer()) % kMaxRails;
  active_ = (up & (1U << preferred)) != 0 || up == 0 ? preferred : 1 - preferred;
  recv_rail_ = active_;
}

Status RailEndpoint::post(std::span<const WorkRequest> requests) noexcept {
  if (requests.empty()) return Status::ok;
  if (log_tail_ - log_head_ + requests.size() > log_.size()) return Status::busy;
  if (dead_[active_]) return Status::peer_lost;
  std::uint32_t since = since_signaled_;
  for (std::size_t i = 0; i < requests.size(); ++i) {
    scratch_[i] = requests[i];
    scratch_[i].signaled = requests[i].signaled || ++since >= kSignalEvery;
    if (scratch_[i].signaled) since = 0;
  }
  const Status st = qps_[active_]->post({scratch_.data(), requests.size()});
  if (st != Status::ok && st != Status::error) return st;  // nothing taken
  // Taken (or partly, by a queue pair in error): logged, so a move redoes it.
  since_signaled_ = since;
  for (std::size_t i = 0; i < requests.size(); ++i)
    log_[log_tail_++ % log_.size()] = Logged{requests[i], scratch_[i].signaled};
  if (st == Status::error && !fail_over(active_)) return st;
  return Status::ok;
}

void RailEndpoint::top_up_receives(std::size_t r) noexcept {
  while (!dead_[r] && rail_recvs_[r] < caller_recvs_) {
    if (qps_[r]->post_recv(0, nullptr, 0, 0) != Status::ok) return;
    ++rail_recvs_[r];
  }
}

Status RailEndpoint::post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                               std::size_t length) noexcept {
  // Posted on both rails: the peer may move its sends to the other one at
  // any time, and a write there with no receive would stall it.
  bool taken = false;
  Status refused = Status::peer_lost;
  for (std::size_t r = 0; r < kMaxRails; ++r) {
    if (dead_[r]) continue;
    if (rail_recvs_[r] > caller_recvs_) {  // one to spare from a receive the other rail took
      taken = true;
      continue;
    }
    const Status st = qps_[r]->post_recv(wr_id, buffer, offset, length);
    if (st == Status::ok) {
      ++rail_recvs_[r];
      taken = true;
    } else {
      refused = st;
    }
  }
  if (!taken) return refused;
  ++caller_recvs_;
  return Status::ok;
}

bool RailEndpoint::on_completion(std::size_t r, const ibv_wc& wc) noexcept {
  if (wc.status != IBV_WC_SUCCESS) {
    if (dead_[r]) return false;  // the flushes behind a rail's first error
    dead_[r] = true;
    if (r != active_) return false;  // the idle rail's receives, flushed
    if (!is_path_failure(wc.status)) {
      moved_ = true;  // the connection is done for on any rail: the caller hears why
      return true;
    }
    return !fail_over(r);
  }
  if ((wc.opcode & IBV_WC_RECV) == 0) {  // ours, in order on the active rail
    if (r != active_) return false;      // done on a rail left behind: redone on this one
    // Retires the log up to the request it signals (completions in order).
    while (log_head_ < log_tail_) {
      const Logged& e = log_[log_head_++ % log_.size()];
      if (is_message(e.wr)) ++acked_messages_;
      if (e.signaled) return e.wr.signaled;
    }
    return false;
  }
  --rail_recvs_[r];
  if (r != recv_rail_) {
    // The peer moved: count what the old rail delivered, then how many of
    // the peer's replays we already have (it wrote its count before them).
    cq_.drain(recv_rail_);
    recv_rail_ = r;
    std::uint64_t acked = 0;
    std::memcpy(&acked, word_->data(), sizeof(acked));
    replays_to_drop_ = received_messages_ > acked ? received_messages_ - acked : 0;
    std::fprintf(stderr,
                 "tilewire: rank %d: rank %d's connection came over to rail %s; %llu of its redone "
                 "messages had landed already and are dropped\n",
                 dev_.rank(), peer(), dev_.rail(r).name().c_str(),
                 static_cast<unsigned long long>(replays_to_drop_));
  }
  if (replays_to_drop_ > 0) {
    --replays_to_drop_;
    top_up_receives(r);
    return false;
  }
  ++received_messages_;
  --caller_recvs_;
  return true;
}

bool RailEndpoint::on_fatal(std::size_t r) noexcept {
  if (dead_[r]) return true;
  dead_[r] = true;
  return r != active_ || fail_over(r);
}

void RailEndpoint::on_port_down(std::size_t r) noexcept {
  if (dead_[r]) return;
  dead_[r] = true;
  qps_[r]->force_error();
  if (r != active_ || fail_over(r)) return;
  // No rail left: the caller hears it as a lost peer.
  cq_.push_pending(async_error(peer(), Status::peer_lost, IBV_EVENT_PORT_ERR));
}

bool RailEndpoint::fail_over(std::size_t from) noexcept {
  const std::size_t to = 1 - from;
  if (moved_ || dead_[to]) return false;
  moved_ = true;
  active_ = to;
  // Before the redone requests (in order on the new queue pair): how many
  // of our messages the peer certainly has.
  std::memcpy(word_->data() + sizeof(std::uint64_t), &acked_messages_, sizeof(acked_messages_));
  const WorkRequest note{kInternalWrId,
                         WorkOp::write,
                         word_.get(),
                         sizeof(std::uint64_t),
                         sizeof(std::uint64_t),
                         peer_word_,
                         0,
                         0,
                         false};
  if (qps_[to]->post({&note, 1}) != Status::ok) return false;
  const std::uint64_t redo = log_tail_ - log_head_;
  for (std::uint64_t k = log_head_; k < log_tail_; ++k) {
    WorkRequest wr = log_[k % log_.size()].wr;
    wr.signaled = log_[k % log_.size()].signaled;  // as first posted: retiring stays in step
    if (qps_[to]->post({&wr, 1}) != Status::ok) return false;
  }
  top_up_receives(to);
  dev_.count_move();
  std::fprintf(stderr,
               "tilewire: rank %d: the connection to rank %d moved from rail %s to %s (%llu work "
               "requests redone)\n",
               dev_.rank(), peer(), dev_.rail(from).name().c_str(), dev_.rail(to).name().c_str(),
               static_cast<unsigned long long>(redo));
  return true;
}

}  // namespace tw::verbs::detail
