// The shm completion queue: a ring in the owner's arena that peers push
// into; a waiter spins, yields, then sleeps on its eventfd, and a peer's
// hang-up on its endpoint socket becomes a peer_lost completion.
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
#include "shm_fence.hpp"

namespace tw::verbs::detail {

int ShmCompletionQueue::poll(std::span<Completion> out) noexcept {
  int n = 0;
  while (n < static_cast<int>(out.size())) {
    Completion& c = out[static_cast<std::size_t>(n)];
    if (!ring_pop(ring_, c)) break;
    if (c.opcode == Opcode::recv || c.opcode == Opcode::recv_rdma_with_imm) {
      ShmEndpoint* ep = c.wr_id < by_id_.size() ? by_id_[c.wr_id] : nullptr;
      c.wr_id = ep != nullptr ? ep->take_wr_id() : 0;
    }
    ++n;
  }
  return n;
}

void ShmCompletionQueue::attach(ShmEndpoint* ep) {
  std::lock_guard lock(attach_mu_);
  if (by_id_.size() <= ep->id()) by_id_.resize(ep->id() + 1, nullptr);
  by_id_[ep->id()] = ep;
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.u64 = ep->id() + 1;
  if (::epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, ep->socket(), &ev) != 0)
    throw_errno("epoll_ctl", errno, "(shm endpoint to rank " + std::to_string(ep->peer()) + ")");
}

void ShmCompletionQueue::detach(ShmEndpoint* ep) noexcept {
  std::lock_guard lock(attach_mu_);
  if (ep->id() < by_id_.size()) by_id_[ep->id()] = nullptr;
  // Gone already if its peer was reported lost; ENOENT is fine then.
  if (ep->socket() >= 0) ::epoll_ctl(epoll_.get(), EPOLL_CTL_DEL, ep->socket(), nullptr);
}

void ShmCompletionQueue::peer_closed(std::uint64_t id) noexcept {
  std::lock_guard lock(attach_mu_);
  ShmEndpoint* ep = id < by_id_.size() ? by_id_[id] : nullptr;
  if (ep == nullptr) return;
  ::epoll_ctl(epoll_.get(), EPOLL_CTL_DEL, ep->socket(), nullptr);  // report once
  if (!ep->mark_lost()) return;
  Completion c;
  c.peer = ep->peer();
  c.opcode = Opcode::error;
  c.status = Status::peer_lost;
  c.detail = EPIPE;
  c.detail_kind = DetailKind::errno_value;
  push_local(c);
}

int ShmCompletionQueue::wait(std::span<Completion> out, Deadline deadline) noexcept {
  // Poll after every pause: a completion is one cache-line transfer away.
  if (const int n = spin(out); n > 0) return n;
  // Then yield between polls for a while: when ranks outnumber cores the
  // peer we wait for needs this core, and a yielding rank stays runnable, so
  // it answers without a wakeup (which costs tens of microseconds in a VM).
  // Only then block.
  const std::int64_t yield_until = now_ns() + yield_ns_;
  while (now_ns() < yield_until) {
    sched_yield();
    if (const int n = poll(out); n > 0) return n;
  }
  bool short_sleep = false;
  for (;;) {
    ring_->armed.store(1, std::memory_order_relaxed);
    if (ring_->producers_fence.load(std::memory_order_relaxed) != 0) {
      std::atomic_thread_fence(std::memory_order_seq_cst);
    } else if (!heavy_fence()) {
      // From now on producers fence too. One that skipped its fence just
      // before may have missed `armed`: sleep 1 ms at most this time.
      ring_->producers_fence.store(1, std::memory_order_relaxed);
      short_sleep = true;
    }
    if (const int n = poll(out); n > 0) {
      ring_->armed.store(0, std::memory_order_relaxed);
      return n;
    }
    int timeout = deadline.poll_timeout_ms();
    if (short_sleep && (timeout < 0 || timeout > 1)) timeout = 1;
    epoll_event events[16];
    const int r = ::epoll_wait(epoll_.get(), events, 16, timeout);
    for (int i = 0; i < r; ++i) {
      if (events[i].data.u64 == 0) {
        std::uint64_t v = 0;
        [[maybe_unused]] const ssize_t got = ::read(eventfd_.get(), &v, sizeof(v));
      } else {
        peer_closed(events[i].data.u64 - 1);
      }
    }
    ring_->armed.store(0, std::memory_order_relaxed);
    if (const int n = poll(out); n > 0) return n;
    if (timeout == 0 || deadline.expired()) return 0;
  }
}

}  // namespace tw::verbs::detail
