// Liveness (liveness.hpp): the extra connection to the root, its watcher
// thread, and the three messages it carries.
#include "liveness.hpp"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "tilewire/core/error.hpp"

namespace tw::verbs {
namespace {

enum Kind : std::uint32_t { kHello = 1, kBye = 2, kLost = 3 };
struct Message {
  std::uint32_t kind = 0;
  std::int32_t rank = -1;
  std::uint64_t job_hash = 0;  // kHello only
};
static_assert(sizeof(Message) == 16);

// Whole messages or nothing: they are 16 bytes, sent with one call each.
bool send_message(int fd, const Message& m) noexcept {
  return ::send(fd, &m, sizeof(m), MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof(m));
}
// false: the connection closed or broke (a message cut short counts as that).
bool recv_message(int fd, Message& m) noexcept {
  ssize_t n;
  do {
    n = ::recv(fd, &m, sizeof(m), MSG_WAITALL);
  } while (n < 0 && errno == EINTR);
  return n == static_cast<ssize_t>(sizeof(m));
}

void wait_readable(int fd, Deadline d, const std::string& what) {
  pollfd p{fd, POLLIN, 0};
  for (;;) {
    const int r = ::poll(&p, 1, d.poll_timeout_ms());
    if (r > 0) return;
    if (r == 0) throw Error("liveness: timed out " + what);
    if (errno != EINTR) throw_errno("poll", errno, "(liveness)");
  }
}

}  // namespace

Liveness::Liveness(int rank, std::vector<UniqueFd> peers)
    : rank_(rank),
      peers_(std::move(peers)),
      left_(peers_.size(), false),
      wake_(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)) {
  if (!wake_) throw_errno("eventfd", errno, "(liveness)");
  watcher_ = std::thread([this] { watch(); });
}

std::unique_ptr<Liveness> Liveness::accept(UniqueFd listener, int size, std::uint64_t job_hash,
                                           Deadline d) {
  std::vector<UniqueFd> peers(static_cast<std::size_t>(size));
  int joined = 1;
  while (joined < size) {
    wait_readable(listener.get(), d,
                  "waiting for ranks' liveness connections (" + std::to_string(joined) + " of " +
                      std::to_string(size) + ")");
    UniqueFd s(::accept4(listener.get(), nullptr, nullptr, SOCK_CLOEXEC));
    if (!s) continue;
    Message hello;
    try {
      wait_readable(s.get(), Deadline::after(std::chrono::seconds(5)), "for a hello");
    } catch (const Error&) {
      continue;  // a stray connection that said nothing: drop it
    }
    if (!recv_message(s.get(), hello) || hello.kind != kHello || hello.job_hash != job_hash ||
        hello.rank <= 0 || hello.rank >= size || peers[static_cast<std::size_t>(hello.rank)])
      continue;  // not one of ours: refused, keep waiting
    peers[static_cast<std::size_t>(hello.rank)] = std::move(s);
    ++joined;
  }
  return std::unique_ptr<Liveness>(new Liveness(0, std::move(peers)));
}

std::unique_ptr<Liveness> Liveness::join(const sockaddr_storage& root, socklen_t root_len, int rank,
                                         std::uint64_t job_hash, Deadline d) {
  UniqueFd s(::socket(root.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s) throw_errno("socket", errno, "(liveness)");
  while (::connect(s.get(), reinterpret_cast<const sockaddr*>(&root), root_len) != 0) {
    const int err = errno;
    if (err != EINTR && err != ECONNREFUSED && err != EAGAIN)
      throw Error(std::string("liveness: rank ") + std::to_string(rank) +
                  " could not reach the root: " + std::strerror(err));
    if (d.expired()) throw Error("liveness: timed out connecting to the root");
    usleep(5'000);
    s.reset(::socket(root.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (!s) throw_errno("socket", errno, "(liveness)");
  }
  const int one = 1;
  setsockopt(s.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  if (!send_message(s.get(), Message{kHello, rank, job_hash}))
    throw Error("liveness: rank " + std::to_string(rank) +
                " could not greet the root: " + std::strerror(errno));
  std::vector<UniqueFd> peers;
  peers.push_back(std::move(s));
  return std::unique_ptr<Liveness>(new Liveness(rank, std::move(peers)));
}

Liveness::~Liveness() {
  const std::uint64_t one = 1;
  (void)!::write(wake_.get(), &one, sizeof(one));
  if (watcher_.joinable()) watcher_.join();
  // After the watcher: nothing else writes these sockets now.
  for (std::size_t i = 0; i < peers_.size(); ++i)
    if (peers_[i] && !left_[i]) send_message(peers_[i].get(), Message{kBye, rank_, 0});
}

std::string Liveness::reason() const {
  const std::lock_guard<std::mutex> lock(mu_);
  return lost_ranks_.empty() ? std::string() : lost_ranks_.front().second;
}

const std::string* Liveness::why_lost_locked(int rank) const noexcept {
  for (const auto& [r, why] : lost_ranks_)
    if (r == rank) return &why;
  return nullptr;
}

bool Liveness::is_lost(int rank) const noexcept {
  if (lost() < 0) return false;  // nobody lost yet: no lock
  const std::lock_guard<std::mutex> lock(mu_);
  return why_lost_locked(rank) != nullptr;
}

std::string Liveness::reason_of(int rank) const {
  const std::lock_guard<std::mutex> lock(mu_);
  const std::string* why = why_lost_locked(rank);
  return why != nullptr ? *why : std::string();
}

void Liveness::mark_lost(int rank, const std::string& why) {
  {
    const std::lock_guard<std::mutex> lock(mu_);
    // Heard twice (the root's word and a closed socket): named once.
    if (why_lost_locked(rank) != nullptr) return;
    lost_ranks_.emplace_back(rank, why);
    // The first loss stays the one named by lost().
    if (lost_.load(std::memory_order_relaxed) < 0) lost_.store(rank, std::memory_order_release);
  }
  known_.notify_all();
}

int Liveness::await_lost(Deadline d) const {
  std::unique_lock<std::mutex> lock(mu_);
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::nanoseconds(std::max<std::int64_t>(d.at_ns() - now_ns(), 0));
  known_.wait_until(lock, until, [&] { return lost_.load(std::memory_order_relaxed) >= 0; });
  return lost_.load(std::memory_order_relaxed);
}

void Liveness::watch() {
  std::vector<pollfd> fds;
  std::vector<int> who;  // fds[i + 1] watches rank who[i] (its index in peers_)
  for (;;) {
    fds.assign(1, pollfd{wake_.get(), POLLIN, 0});
    who.clear();
    for (std::size_t i = 0; i < peers_.size(); ++i)
      if (peers_[i] && !left_[i]) {
        fds.push_back(pollfd{peers_[i].get(), POLLIN, 0});
        who.push_back(static_cast<int>(i));
      }
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      return;  // cannot watch: the deadlines still hold
    }
    // The destructor: stop, but after what this poll saw besides. A rank
    // that fails its frame because a peer died may leave before this
    // thread was scheduled to see that death; the root then still tells
    // the others which rank was lost, before its goodbye, so they do not
    // blame the root (or another survivor leaving after it).
    const bool stopping = fds[0].revents != 0;
    for (std::size_t j = 1; j < fds.size(); ++j) {
      if (fds[j].revents == 0) continue;
      const auto i = static_cast<std::size_t>(who[j - 1]);
      Message m;
      const bool got = recv_message(peers_[i].get(), m);
      if (got && m.kind == kBye) {
        left_[i] = true;  // left cleanly: not lost
        if (rank_ == 0) peers_[i].reset();
        continue;
      }
      if (rank_ != 0) {  // the root's connection
        if (got && m.kind == kLost) {
          mark_lost(m.rank, "rank " + std::to_string(m.rank) +
                                "'s process ended (the root saw its liveness connection close)");
          continue;
        }
        if (!got) {
          mark_lost(0, "rank 0's process ended (its liveness connection closed)");
          left_[i] = true;  // nothing more to hear there
        }
        continue;
      }
      if (got) continue;  // nothing else is sent to the root
      const int r = static_cast<int>(i);
      mark_lost(r, "rank " + std::to_string(r) +
                       "'s process ended (its liveness connection to the root closed)");
      peers_[i].reset();
      for (std::size_t k = 1; k < peers_.size(); ++k)
        if (peers_[k] && !left_[k]) send_message(peers_[k].get(), Message{kLost, r, 0});
    }
    if (stopping) return;
  }
}

}  // namespace tw::verbs
