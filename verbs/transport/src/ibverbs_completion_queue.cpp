// The ibverbs completion queue: poll, translate work completions, and block
// on the completion channel (with the device's async events) past the spin.
#include "backends.hpp"
#include "ibverbs_backend.hpp"

namespace tw::verbs::detail {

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

// Work completions taken from the device per ibv_poll_cq call.
constexpr int kPollBatch = 32;

int IbvCompletionQueue::poll(std::span<Completion> out) noexcept {
  int n = 0;
  while (n < static_cast<int>(out.size()) && !pending_.empty()) {
    out[static_cast<std::size_t>(n++)] = pending_.back();
    pending_.pop_back();
  }
  ibv_wc wc[kPollBatch];
  while (n < static_cast<int>(out.size())) {
    const int want = std::min<int>(kPollBatch, static_cast<int>(out.size()) - n);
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
      out[static_cast<std::size_t>(n++)] = completion_from_wc(w, ep != nullptr ? ep->peer() : -1);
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
        pending_.push_back(async_error(it->second->peer(), Status::remote_error, type));
      }
    } else {
      std::fprintf(stderr, "tilewire: %s: async event: %s\n", dev_.name().c_str(),
                   ibv_event_type_str(type));
    }
    ibv_ack_async_event(&ev);
  }
}

void IbvCompletionQueue::take_event() noexcept {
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
    if (r > 0 && (p[0].revents & POLLIN) != 0) take_event();
    if (r > 0 && (p[1].revents & POLLIN) != 0) drain_async_events();
    if (const int n = poll(out); n > 0) return n;
    if (timeout == 0 || deadline.expired()) return 0;
  }
}

}  // namespace tw::verbs::detail
