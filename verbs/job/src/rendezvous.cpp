// Rendezvous: a listener thread that stores what peers post, one short TCP
// connection per post (header, blob, a one-byte answer).
#include "tilewire/verbs/rendezvous.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>

#include "tilewire/verbs/detail/job_key.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::verbs {
namespace {

constexpr std::uint32_t kMagic = 0x54575256;         // "TWRV": a blob
constexpr std::uint32_t kFailureMagic = 0x54575246;  // "TWRF": the poster gave up; its reason
constexpr std::uint32_t kVersion = 1;
// A setup blob is an endpoint address or a few memory keys: anything far
// larger is not ours.
constexpr std::uint32_t kMaxBlobBytes = 64 * 1024;
// How long the listener gives one poster to deliver its request: a peer
// that connects and stalls delays the others' posts by at most this.
constexpr std::chrono::milliseconds kServeTimeout{2000};

struct Request {
  std::uint32_t magic;
  std::uint32_t version;
  std::uint64_t job_hash;
  std::int32_t from;
  std::uint32_t length;
  std::uint64_t tag;
};
static_assert(sizeof(Request) == 32);

struct WireAddress {
  std::uint32_t ipv4;
  std::uint16_t port;
  std::uint16_t pad;
};
static_assert(sizeof(WireAddress) == 8);

// Reads or writes all `n` bytes before the deadline: 0, or an errno value
// (ETIMEDOUT at the deadline, EPIPE when the other side closed).
int transfer(int fd, void* data, std::size_t n, Deadline d, bool out) {
  auto* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t got =
        out ? ::send(fd, p, n, MSG_NOSIGNAL | MSG_DONTWAIT) : ::recv(fd, p, n, MSG_DONTWAIT);
    if (got > 0) {
      p += got;
      n -= static_cast<std::size_t>(got);
      continue;
    }
    if (got == 0) return EPIPE;
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) return errno;
    pollfd pf{fd, static_cast<short>(out ? POLLOUT : POLLIN), 0};
    const std::int64_t left = d.at_ns() - now_ns();
    if (left <= 0) return ETIMEDOUT;
    if (::poll(&pf, 1, static_cast<int>(std::min<std::int64_t>(left / 1'000'000 + 1, 1000))) < 0 &&
        errno != EINTR)
      return errno;
  }
  return 0;
}

// The address other ranks reach this one on: the bootstrap's interface,
// else the host name's first IPv4 address, else loopback (one host).
std::uint32_t reachable_ipv4(const Bootstrap& boot) {
  if (const std::uint32_t a = boot.local_ipv4(); a != 0) return a;
  char host[256] = {};
  if (boot.size() > 1 && gethostname(host, sizeof(host) - 1) == 0) {
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    if (getaddrinfo(host, nullptr, &hints, &res) == 0 && res != nullptr) {
      const std::uint32_t a = reinterpret_cast<const sockaddr_in*>(res->ai_addr)->sin_addr.s_addr;
      freeaddrinfo(res);
      return a;
    }
  }
  return htonl(INADDR_LOOPBACK);
}

// The error of a peer that posted its reason for giving up.
Error gave_up(int peer, const Blob& reason) {
  return Error(
      "rendezvous with rank " + std::to_string(peer) + ": rank " + std::to_string(peer) +
      " gave up: " + std::string(reinterpret_cast<const char*>(reason.data()), reason.size()));
}

}  // namespace

Rendezvous::Rendezvous(Bootstrap& boot)
    : boot_(boot), job_hash_(detail::job_key_hash(boot.job_key())) {
  const std::uint32_t ip = reachable_ipv4(boot);
  listen_.reset(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!listen_) throw_errno("socket", errno, "(rendezvous listener)");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = ip;
  a.sin_port = 0;
  if (::bind(listen_.get(), reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) {
    char text[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &ip, text, sizeof(text));
    throw_errno("bind", errno, std::string("(rendezvous listener on ") + text + ")");
  }
  if (::listen(listen_.get(), 128) != 0) throw_errno("listen", errno, "(rendezvous listener)");
  socklen_t len = sizeof(a);
  getsockname(listen_.get(), reinterpret_cast<sockaddr*>(&a), &len);
  wake_.reset(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK));
  if (!wake_) throw_errno("eventfd", errno, "(rendezvous listener)");
  thread_ = std::thread([this] { serve(); });

  const WireAddress mine{ip, a.sin_port, 0};
  std::vector<Blob> all;
  try {
    all = boot.allgather(std::as_bytes(std::span(&mine, 1)));
  } catch (...) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t w = ::write(wake_.get(), &one, sizeof(one));
    thread_.join();
    throw;
  }
  book_.resize(all.size());
  for (std::size_t r = 0; r < all.size(); ++r) {
    WireAddress w{};
    if (all[r].size() == sizeof(w)) std::memcpy(&w, all[r].data(), sizeof(w));
    book_[r] = Address{w.ipv4, w.port};
  }
}

Rendezvous::~Rendezvous() {
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t w = ::write(wake_.get(), &one, sizeof(one));
  if (thread_.joinable()) thread_.join();
}

std::uint64_t Rendezvous::refused() const {
  std::lock_guard lock(mu_);
  return refused_;
}

std::string Rendezvous::address(int rank) const {
  if (rank < 0 || rank >= static_cast<int>(book_.size())) return "?";
  const Address& a = book_[static_cast<std::size_t>(rank)];
  char text[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.ipv4, text, sizeof(text));
  return std::string(text) + ":" + std::to_string(ntohs(a.port));
}

void Rendezvous::serve() noexcept {
  for (;;) {
    pollfd p[2] = {{listen_.get(), POLLIN, 0}, {wake_.get(), POLLIN, 0}};
    if (::poll(p, 2, -1) < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if ((p[1].revents & POLLIN) != 0) return;
    if ((p[0].revents & POLLIN) == 0) continue;
    UniqueFd conn(::accept4(listen_.get(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK));
    if (!conn) continue;
    const bool stored = serve_one(conn.get());
    const std::uint8_t answer = stored ? 0 : 1;
    (void)transfer(conn.get(), const_cast<std::uint8_t*>(&answer), 1,
                   Deadline::after(kServeTimeout), true);
  }
}

bool Rendezvous::serve_one(int conn) noexcept {
  const Deadline d = Deadline::after(kServeTimeout);
  Request h{};
  bool ok = transfer(conn, &h, sizeof(h), d, false) == 0 &&
            (h.magic == kMagic || h.magic == kFailureMagic) && h.version == kVersion &&
            h.job_hash == job_hash_ && h.from >= 0 && h.from < boot_.size() &&
            h.length <= kMaxBlobBytes;
  Blob blob;
  if (ok) {
    blob.resize(h.length);
    ok = transfer(conn, blob.data(), blob.size(), d, false) == 0;
  }
  std::lock_guard lock(mu_);
  if (!ok) {
    ++refused_;
    return false;
  }
  inbox_[{h.from, h.tag}] = Posted{std::move(blob), h.magic == kFailureMagic};
  arrived_.notify_all();
  return true;
}

void Rendezvous::post(int peer, std::uint64_t tag, std::span<const std::byte> blob,
                      Deadline deadline) {
  try {
    send(peer, kMagic, tag, blob, deadline);
  } catch (const Error&) {
    // A peer that gave up and left told us why first: that is the error.
    std::lock_guard lock(mu_);
    for (const auto& [key, got] : inbox_)
      if (key.first == peer && got.failure) throw gave_up(peer, got.blob);
    throw;
  }
}

void Rendezvous::post_failure(int peer, std::uint64_t tag, const std::string& why,
                              Deadline deadline) noexcept {
  try {
    const std::string text = why.substr(0, kMaxBlobBytes);
    send(peer, kFailureMagic, tag, std::as_bytes(std::span(text.data(), text.size())), deadline);
  } catch (...) {  // the peer learns at its deadline instead
  }
}

void Rendezvous::send(int peer, std::uint32_t magic, std::uint64_t tag,
                      std::span<const std::byte> blob, Deadline deadline) {
  const std::string who = "rendezvous with rank " + std::to_string(peer);
  if (peer < 0 || peer >= static_cast<int>(book_.size()))
    throw Error(who + ": no such rank (0.." + std::to_string(book_.size() - 1) + ")");
  const Address& to = book_[static_cast<std::size_t>(peer)];
  UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!s) throw_errno("socket", errno, "(" + who + ")");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = to.ipv4;
  a.sin_port = to.port;
  if (::connect(s.get(), reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0 &&
      errno != EINPROGRESS)
    throw Error(who + ": connect: " + std::strerror(errno) + " (did it exit?)");
  Request h{magic, kVersion, job_hash_, boot_.rank(), static_cast<std::uint32_t>(blob.size()), tag};
  int err = transfer(s.get(), &h, sizeof(h), deadline, true);
  if (err == 0 && !blob.empty())
    err = transfer(s.get(), const_cast<std::byte*>(blob.data()), blob.size(), deadline, true);
  std::uint8_t answer = 1;
  if (err == 0) err = transfer(s.get(), &answer, 1, deadline, false);
  if (err == ETIMEDOUT)
    throw Error(who + " at " + address(peer) + ": deadline passed (is that rank alive?)");
  if (err == ECONNREFUSED || err == EPIPE || err == ECONNRESET)
    throw Error(who + ": peer lost: its listener is gone (" + std::strerror(err) + ")");
  if (err != 0) throw Error(who + ": " + std::strerror(err));
  if (answer != 0) throw Error(who + ": refused (another job's key, or a different tilewire)");
}

Blob Rendezvous::take(int peer, std::uint64_t tag, Deadline deadline) {
  std::unique_lock lock(mu_);
  for (;;) {
    if (auto it = inbox_.find({peer, tag}); it != inbox_.end()) {
      Posted got = std::move(it->second);
      inbox_.erase(it);
      if (got.failure) throw gave_up(peer, got.blob);
      return std::move(got.blob);
    }
    if (boot_.is_lost(peer))
      throw Error("rendezvous with rank " + std::to_string(peer) +
                  ": peer lost: " + boot_.lost_reason(peer));
    const std::int64_t left = deadline.at_ns() - now_ns();
    if (left <= 0)
      throw Error("rendezvous with rank " + std::to_string(peer) +
                  ": deadline passed waiting for its setup (is that rank alive and in the same "
                  "frame?)");
    arrived_.wait_for(lock, std::chrono::nanoseconds(std::min<std::int64_t>(
                                left, std::chrono::nanoseconds(kLivenessSlice).count())));
  }
}

}  // namespace tw::verbs
