// The TCP rendezvous: every rank connects to the root, says who it is and
// which job it belongs to; collectives go through the root as length-prefixed
// frames. Each step has a deadline, so a rank that never comes or dies is
// named in the error instead of hanging the job.
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <cstring>
#include <string>

#include "launcher_root.hpp"
#include "liveness.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/detail/job_key.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::verbs {
namespace {

constexpr std::uint32_t kMagic = 0x54574253;  // "TWBS"
// 2: a collective's blobs travel packed, one frame a rank each way.
constexpr std::uint32_t kVersion = 2;

struct Hello {
  std::uint32_t magic;
  std::uint32_t version;
  std::int32_t rank;
  std::int32_t size;
  std::uint64_t job_hash;
};
static_assert(sizeof(Hello) == 24);

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : nullptr;
}

int env_int(const char* name, const char* value) {
  int v = 0;
  const char* end = value + std::strlen(value);
  auto [p, ec] = std::from_chars(value, end, v);
  if (ec != std::errc{} || p != end || v < 0) {
    throw Error(std::string(name) + "='" + value + "' is not a non-negative integer");
  }
  return v;
}

Hello hello_of(const BootstrapConfig& c) {
  return Hello{kMagic, kVersion, c.rank, c.size, detail::job_key_hash(c.job_key)};
}

std::string peer_name(int rank) {
  return rank == 0 ? "root (rank 0)" : "rank " + std::to_string(rank);
}

// A collective's blobs for one rank, packed into one frame so the root
// sends one frame a rank, not one a blob (N^2 frames at N ranks): each
// entry is (u32 rank, u64 length, bytes); ranks without a blob are left out,
// so an alltoall of neighbours' addresses costs what they hold, not N^2.
void pack_blob(Blob& out, std::uint32_t rank, std::span<const std::byte> data) {
  const std::uint64_t len = data.size();
  const std::size_t at = out.size();
  out.resize(at + sizeof(rank) + sizeof(len) + data.size());
  std::memcpy(out.data() + at, &rank, sizeof(rank));
  std::memcpy(out.data() + at + sizeof(rank), &len, sizeof(len));
  if (!data.empty()) std::memcpy(out.data() + at + sizeof(rank) + sizeof(len), data.data(), len);
}

// Calls `take(rank, bytes)` for each entry of `packed`; a frame that does
// not parse (a rank outside the job, a length past the end, a rank twice)
// is an error naming its sender.
template <typename Take>
void unpack_blobs(const Blob& packed, std::size_t ranks, const std::string& from, Take take) {
  std::vector<bool> seen(ranks, false);
  std::size_t at = 0;
  while (at < packed.size()) {
    std::uint32_t rank = 0;
    std::uint64_t len = 0;
    if (packed.size() - at < sizeof(rank) + sizeof(len))
      throw Error("bootstrap: a malformed collective frame from " + from + " (truncated entry)");
    std::memcpy(&rank, packed.data() + at, sizeof(rank));
    std::memcpy(&len, packed.data() + at + sizeof(rank), sizeof(len));
    at += sizeof(rank) + sizeof(len);
    if (rank >= ranks || seen[rank])
      throw Error("bootstrap: a malformed collective frame from " + from + " (rank " +
                  std::to_string(rank) +
                  (rank >= ranks ? " is not a rank of the job)" : " twice)"));
    if (len > packed.size() - at)
      throw Error("bootstrap: a malformed collective frame from " + from + " (blob of rank " +
                  std::to_string(rank) + " runs past its end)");
    seen[rank] = true;
    take(rank, std::span(packed.data() + at, static_cast<std::size_t>(len)));
    at += static_cast<std::size_t>(len);
  }
}

void set_nodelay(int fd) {
  const int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
}

// Wait for `events` on fd, or throw naming the peer when the deadline
// passes; with the job's liveness, name a rank lost meanwhile (a collective
// waits on the root, which may be waiting on the dead rank).
void wait_fd(int fd, short events, Deadline d, int peer, const char* what,
             const Liveness* live = nullptr) {
  pollfd p{fd, events, 0};
  for (;;) {
    const Deadline slice = Deadline::after(kLivenessSlice);
    const Deadline until = live != nullptr && slice.at_ns() < d.at_ns() ? slice : d;
    const int r = ::poll(&p, 1, until.poll_timeout_ms());
    if (r > 0) return;
    if (r == 0 && live != nullptr && live->lost() >= 0)
      throw Error("bootstrap: peer lost: " + live->reason() + " (while " + what + " " +
                  peer_name(peer) + ")");
    if (r == 0 && d.expired()) {
      throw Error(std::string("bootstrap: timed out ") + what + " " + peer_name(peer) +
                  " (raise TW_BOOTSTRAP_TIMEOUT_MS, or is that rank alive?)");
    }
    if (r < 0 && errno != EINTR) throw_errno("poll", errno, "(bootstrap)");
  }
}

void send_all(int fd, const void* data, std::size_t len, Deadline d, int peer,
              const Liveness* live = nullptr) {
  const auto* p = static_cast<const char*>(data);
  while (len > 0) {
    wait_fd(fd, POLLOUT, d, peer, "sending to", live);
    const ssize_t n = ::send(fd, p, len, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      throw Error("bootstrap: connection to " + peer_name(peer) +
                  " broke: " + std::strerror(errno));
    }
    p += n;
    len -= static_cast<std::size_t>(n);
  }
}

void recv_all(int fd, void* data, std::size_t len, Deadline d, int peer,
              const Liveness* live = nullptr) {
  auto* p = static_cast<char*>(data);
  while (len > 0) {
    wait_fd(fd, POLLIN, d, peer, "waiting for", live);
    const ssize_t n = ::recv(fd, p, len, 0);
    // The root closes when it gave up on a rank that died: its liveness
    // message said which, before the close.
    if (n == 0 && live != nullptr && live->lost() >= 0 && live->lost() != peer)
      throw Error("bootstrap: peer lost: " + live->reason() + " (then " + peer_name(peer) +
                  " closed its connection)");
    if (n == 0)
      throw Error("bootstrap: peer lost: " + peer_name(peer) +
                  " closed its connection (did it exit or die?)");
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      throw Error("bootstrap: connection to " + peer_name(peer) +
                  " broke: " + std::strerror(errno));
    }
    p += n;
    len -= static_cast<std::size_t>(n);
  }
}

}  // namespace

BootstrapConfig BootstrapConfig::from_environment() {
  BootstrapConfig c;
  struct Pair {
    const char* rank;
    const char* size;
  };
  for (const Pair& p :
       {Pair{"TW_RANK", "TW_SIZE"}, Pair{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"},
        Pair{"PMI_RANK", "PMI_SIZE"}, Pair{"SLURM_PROCID", "SLURM_NTASKS"}}) {
    const char* r = env(p.rank);
    const char* s = env(p.size);
    if (r == nullptr && s == nullptr) continue;
    if (r == nullptr || s == nullptr) {
      throw Error(std::string("bootstrap: ") + (r != nullptr ? p.rank : p.size) + " is set but " +
                  (r != nullptr ? p.size : p.rank) + " is not");
    }
    if (p.rank[0] == 'T') {  // ours: the knob table's strict parser and ranges
      c.rank = static_cast<int>(*core::knob_count(p.rank));
      c.size = static_cast<int>(*core::knob_count(p.size));
    } else {
      c.rank = env_int(p.rank, r);
      c.size = env_int(p.size, s);
    }
    if (c.size < 1 || c.rank >= c.size) {
      throw Error(std::string("bootstrap: ") + p.rank + "=" + r + " is not below " + p.size + "=" +
                  s);
    }
    break;
  }
  if (const auto root_text = core::knob_text("TW_ROOT")) {
    const char* root = root_text->c_str();
    const std::string_view v(root);
    const auto colon = v.rfind(':');
    if (colon == std::string_view::npos || colon == 0) {
      throw Error(std::string("bootstrap: TW_ROOT='") + root + "' is not host:port");
    }
    c.root_host = std::string(v.substr(0, colon));
    const int port = env_int("TW_ROOT port", std::string(v.substr(colon + 1)).c_str());
    if (port < 1 || port > 65535)
      throw Error(std::string("bootstrap: TW_ROOT='") + root + "': bad port");
    c.root_port = static_cast<std::uint16_t>(port);
  }
  if (const auto ms = core::knob_count("TW_BOOTSTRAP_TIMEOUT_MS"))
    c.timeout = std::chrono::milliseconds(*ms);
  if (c.size > 1 && c.root_port == 0) {
    const auto from = detail::launcher_root(c.rank, c.timeout);
    if (!from)
      throw Error("bootstrap: " + std::to_string(c.size) +
                  " ranks but no TW_ROOT=host:port for the rendezvous, and no launcher that "
                  "says where rank 0 is (tw-run sets TW_ROOT; mpirun and srun --mpi=pmix need "
                  "tilewire built with PMIx; srun gives SLURM_JOB_ID and SLURM_STEP_NODELIST)");
    c.root_host = from->host;
    c.root_port = from->port;
    c.job_key = from->job_key;
  }
  if (auto key = core::knob_text("TW_JOB_KEY")) c.job_key = std::move(*key);
  if (c.job_key.empty() && c.size > 1) c.job_key = "port-" + std::to_string(c.root_port);
  return c;
}

Bootstrap::Bootstrap(BootstrapConfig config) : config_(std::move(config)) {
  if (config_.size <= 1) return;
  const Deadline d = Deadline::after(config_.timeout);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string port = std::to_string(config_.root_port);
  if (const int rc = getaddrinfo(config_.root_host.c_str(), port.c_str(), &hints, &res); rc != 0) {
    throw Error("bootstrap: cannot resolve TW_ROOT host '" + config_.root_host +
                "': " + gai_strerror(rc));
  }
  sockaddr_storage addr{};
  std::memcpy(&addr, res->ai_addr, res->ai_addrlen);
  const socklen_t addr_len = res->ai_addrlen;
  freeaddrinfo(res);
  if (config_.rank == 0)
    accept_ranks(addr, addr_len, d);
  else
    join_root(addr, addr_len, d);
  start_liveness(addr, addr_len, d);
}

// The root listens on the bootstrap's address with a port of the kernel's
// choosing and sends it to every rank, which connects (liveness.hpp).
void Bootstrap::start_liveness(const sockaddr_storage& addr, socklen_t addr_len, Deadline d) {
  const std::uint64_t job_hash = hello_of(config_).job_hash;
  sockaddr_storage at = addr;
  auto* in = reinterpret_cast<sockaddr_in*>(&at);
  if (config_.rank == 0) {
    UniqueFd ls(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (!ls) throw_errno("socket", errno, "(bootstrap liveness)");
    in->sin_port = 0;
    if (bind(ls.get(), reinterpret_cast<const sockaddr*>(&at), addr_len) != 0 ||
        listen(ls.get(), 1024) != 0)
      throw_errno("bind/listen", errno, "(bootstrap liveness on " + config_.root_host + ")");
    socklen_t len = addr_len;
    getsockname(ls.get(), reinterpret_cast<sockaddr*>(&at), &len);
    const std::uint16_t port = in->sin_port;  // network order, as it travels
    for (int r = 1; r < config_.size; ++r)
      send_frame(sockets_[static_cast<std::size_t>(r)].get(), std::as_bytes(std::span(&port, 1)), r,
                 d);
    liveness_ = Liveness::accept(std::move(ls), config_.size, job_hash, d);
    return;
  }
  const Blob port = recv_frame(sockets_[0].get(), 0, d);
  if (port.size() != sizeof(in->sin_port)) throw Error("bootstrap: a malformed liveness port");
  std::memcpy(&in->sin_port, port.data(), sizeof(in->sin_port));
  liveness_ = Liveness::join(at, addr_len, config_.rank, job_hash, d);
}

int Bootstrap::lost_rank() const noexcept {
  return liveness_ ? liveness_->lost() : -1;
}

Bootstrap::Blamed Bootstrap::blame(int suspect, const std::string& what) const {
  const int lost = liveness_ ? liveness_->await_lost(Deadline::after(kLivenessSlice)) : -1;
  if (lost < 0 || lost == suspect) return {suspect, what};
  return {lost, liveness_->reason() + "; then rank " + std::to_string(suspect) +
                    "'s connection failed: " + what};
}

std::string Bootstrap::lost_reason() const {
  return liveness_ ? liveness_->reason() : std::string();
}

bool Bootstrap::is_lost(int rank) const noexcept {
  return liveness_ && liveness_->is_lost(rank);
}

std::string Bootstrap::lost_reason(int rank) const {
  return liveness_ ? liveness_->reason_of(rank) : std::string();
}

// The root: listen, then take one hello per rank until all have joined.
// Connections that are not of this job, or repeat a rank, are refused and
// the root keeps waiting; the deadline names the ranks still missing.
void Bootstrap::accept_ranks(const sockaddr_storage& addr, socklen_t addr_len, Deadline d) {
  const std::string where = config_.root_host + ":" + std::to_string(config_.root_port);
  UniqueFd ls(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!ls) throw_errno("socket", errno, "(bootstrap root)");
  const int one = 1;
  setsockopt(ls.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  if (bind(ls.get(), reinterpret_cast<const sockaddr*>(&addr), addr_len) != 0 ||
      listen(ls.get(), 1024) != 0)
    throw_errno("bind/listen", errno, "(bootstrap root on " + where + ")");
  const Hello mine = hello_of(config_);
  sockets_.clear();
  sockets_.resize(static_cast<std::size_t>(config_.size));
  int joined = 1;
  try {
    while (joined < config_.size) {
      wait_fd(ls.get(), POLLIN, d, -1, "waiting for ranks to join; still missing some, e.g.");
      UniqueFd s(accept4(ls.get(), nullptr, nullptr, SOCK_CLOEXEC));
      if (!s) continue;
      set_nodelay(s.get());
      Hello h{};
      try {
        recv_all(s.get(), &h, sizeof(h), Deadline::after(std::chrono::seconds(5)), -1);
      } catch (const Error&) {
        continue;  // a stray connection that said nothing: drop it
      }
      std::uint32_t verdict = 0;
      if (h.magic != kMagic || h.version != kVersion)
        verdict = 1;
      else if (h.job_hash != mine.job_hash)
        verdict = 2;
      else if (h.size != config_.size || h.rank <= 0 || h.rank >= config_.size)
        verdict = 3;
      else if (sockets_[static_cast<std::size_t>(h.rank)])
        verdict = 4;
      try {
        send_all(s.get(), &verdict, sizeof(verdict), d, h.rank);
      } catch (const Error&) {
        verdict = 5;
      }
      if (verdict != 0) continue;  // a stray or mistaken connection: refused, keep waiting
      sockets_[static_cast<std::size_t>(h.rank)] = std::move(s);
      ++joined;
    }
  } catch (const Error&) {
    std::string missing;
    for (int r = 1; r < config_.size; ++r)
      if (!sockets_[static_cast<std::size_t>(r)]) missing += " " + std::to_string(r);
    sockets_.clear();
    throw Error("bootstrap: timed out waiting for ranks to join; missing:" + missing);
  }
}

// Any other rank: the root may not be listening yet, so retry until the
// deadline, then say who we are and hear the root's verdict.
void Bootstrap::join_root(const sockaddr_storage& addr, socklen_t addr_len, Deadline d) {
  UniqueFd s;
  for (;;) {
    s.reset(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (!s) throw_errno("socket", errno, "(bootstrap)");
    if (::connect(s.get(), reinterpret_cast<const sockaddr*>(&addr), addr_len) == 0) break;
    const int err = errno;
    if (d.expired()) {
      throw Error("bootstrap: rank " + std::to_string(config_.rank) +
                  " could not reach the root at " + config_.root_host + ":" +
                  std::to_string(config_.root_port) + ": " + std::strerror(err));
    }
    usleep(10'000);  // the root is not listening yet: try again shortly
  }
  set_nodelay(s.get());
  const Hello mine = hello_of(config_);
  send_all(s.get(), &mine, sizeof(mine), d, 0);
  std::uint32_t verdict = 0;
  recv_all(s.get(), &verdict, sizeof(verdict), d, 0);
  static constexpr const char* kWhy[] = {"",
                                         "protocol version differs",
                                         "wrong job key (TW_JOB_KEY differs)",
                                         "rank or size does not match the root's",
                                         "another process already joined as this rank",
                                         "refused"};
  if (verdict != 0) {
    throw Error(std::string("bootstrap: the root refused rank ") + std::to_string(config_.rank) +
                ": " + kWhy[verdict < 6 ? verdict : 5]);
  }
  sockets_.clear();
  sockets_.push_back(std::move(s));
}

Bootstrap::Bootstrap(BootstrapConfig config, std::unique_ptr<BootstrapCollectives> collectives)
    : config_(std::move(config)), collectives_(std::move(collectives)) {
  if (!collectives_) throw Error("bootstrap: no collectives given");
  if (config_.size < 1 || config_.rank < 0 || config_.rank >= config_.size)
    throw Error("bootstrap: rank " + std::to_string(config_.rank) + " of " +
                std::to_string(config_.size) + " is not a rank of the job");
}

Bootstrap::~Bootstrap() = default;

std::uint32_t Bootstrap::local_ipv4() const noexcept {
  // The root's sockets_[0] is rank 0's own slot (no socket): any accepted one.
  for (const UniqueFd& s : sockets_) {
    if (!s) continue;
    sockaddr_in a{};
    socklen_t len = sizeof(a);
    if (getsockname(s.get(), reinterpret_cast<sockaddr*>(&a), &len) == 0 && a.sin_family == AF_INET)
      return a.sin_addr.s_addr;
  }
  return 0;
}

void Bootstrap::send_frame(int sock, std::span<const std::byte> data, int peer, Deadline d) {
  const std::uint64_t len = data.size();
  send_all(sock, &len, sizeof(len), d, peer, liveness_.get());
  if (len > 0) send_all(sock, data.data(), data.size(), d, peer, liveness_.get());
}

Blob Bootstrap::recv_frame(int sock, int peer, Deadline d) {
  std::uint64_t len = 0;
  recv_all(sock, &len, sizeof(len), d, peer, liveness_.get());
  if (len > (1ULL << 32)) throw Error("bootstrap: oversized frame from " + peer_name(peer));
  Blob b(len);
  if (len > 0) recv_all(sock, b.data(), b.size(), d, peer, liveness_.get());
  return b;
}

std::vector<Blob> Bootstrap::allgather(std::span<const std::byte> mine) {
  if (collectives_) return collectives_->allgather(mine);
  const auto n = static_cast<std::size_t>(config_.size);
  std::vector<Blob> all(n);
  if (n == 1) {
    all[0].assign(mine.begin(), mine.end());
    return all;
  }
  const Deadline d = Deadline::after(config_.timeout);
  if (config_.rank == 0) {
    Blob packed;
    pack_blob(packed, 0, mine);
    all[0].assign(mine.begin(), mine.end());
    for (std::size_t r = 1; r < n; ++r) {
      all[r] = recv_frame(sockets_[r].get(), static_cast<int>(r), d);
      pack_blob(packed, static_cast<std::uint32_t>(r), all[r]);
    }
    for (std::size_t r = 1; r < n; ++r)
      send_frame(sockets_[r].get(), packed, static_cast<int>(r), d);
    return all;
  }
  send_frame(sockets_[0].get(), mine, 0, d);
  const Blob packed = recv_frame(sockets_[0].get(), 0, d);
  unpack_blobs(packed, n, peer_name(0), [&](std::uint32_t r, std::span<const std::byte> b) {
    all[r].assign(b.begin(), b.end());
  });
  return all;
}

std::vector<Blob> Bootstrap::alltoall(const std::vector<Blob>& to_peer) {
  const auto n = static_cast<std::size_t>(config_.size);
  if (to_peer.size() != n) throw Error("bootstrap alltoall: need one blob per rank");
  if (collectives_) return collectives_->alltoall(to_peer);
  if (n == 1) return to_peer;
  const Deadline d = Deadline::after(config_.timeout);
  std::vector<Blob> mine(n);
  if (config_.rank == 0) {
    // What goes to rank j, packed as it arrives (senders in rank order):
    // the root holds the blobs in flight, not an N x N table.
    std::vector<Blob> to(n);
    const auto route = [&](std::uint32_t from, const std::vector<Blob>& row) {
      for (std::size_t j = 0; j < n; ++j)
        if (!row[j].empty()) pack_blob(to[j], from, row[j]);
    };
    route(0, to_peer);
    for (std::size_t i = 1; i < n; ++i) {
      const Blob packed = recv_frame(sockets_[i].get(), static_cast<int>(i), d);
      unpack_blobs(packed, n, peer_name(static_cast<int>(i)),
                   [&](std::uint32_t j, std::span<const std::byte> b) {
                     if (!b.empty()) pack_blob(to[j], static_cast<std::uint32_t>(i), b);
                   });
    }
    for (std::size_t j = 1; j < n; ++j) {
      send_frame(sockets_[j].get(), to[j], static_cast<int>(j), d);
      Blob().swap(to[j]);
    }
    unpack_blobs(to[0], n, "this rank", [&](std::uint32_t i, std::span<const std::byte> b) {
      mine[i].assign(b.begin(), b.end());
    });
    return mine;
  }
  Blob packed;
  for (std::size_t j = 0; j < n; ++j)
    if (!to_peer[j].empty()) pack_blob(packed, static_cast<std::uint32_t>(j), to_peer[j]);
  send_frame(sockets_[0].get(), packed, 0, d);
  unpack_blobs(
      recv_frame(sockets_[0].get(), 0, d), n, peer_name(0),
      [&](std::uint32_t i, std::span<const std::byte> b) { mine[i].assign(b.begin(), b.end()); });
  return mine;
}

void Bootstrap::barrier() {
  if (collectives_) return collectives_->barrier();
  allgather({});
}

}  // namespace tw::verbs
