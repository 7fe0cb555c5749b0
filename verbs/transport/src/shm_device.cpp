// The shm backend: ranks on one host. Each rank's remotely writable memory is
// one memfd arena; a peer maps it (the descriptor travels over an abstract
// Unix socket with SCM_RIGHTS, so nothing appears in the file system), and a
// write is a memcpy into that mapping followed by a completion record pushed
// into the receiver's completion ring with release ordering: the immediate is
// never seen before the data. This file: the device and its handshake; the
// endpoint, completion queue and arena have files of their own.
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

ShmDevice::ShmDevice(DeviceOptions opts) : Device(std::move(opts)) {
  // Register for the asymmetric fence before any peer can connect: a peer
  // that waits on our completions must be able to reach our CPUs with it.
  asymmetric_fence_ready();
  job_key_ = options().job_key;
  if (job_key_.empty()) {
    // A process on its own: any key unique to it will do.
    std::random_device rd;
    job_key_ = "solo-" + std::to_string(getpid()) + "-" + std::to_string(rd());
  }
  job_hash_ = job_key_hash(job_key_);
  listen_.reset(::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!listen_) throw_errno("socket(AF_UNIX)", errno, "(shm device)");
  socklen_t len = 0;
  const sockaddr_un a = abstract_addr(socket_name(rank()), len);
  if (bind(listen_.get(), reinterpret_cast<const sockaddr*>(&a), len) != 0) {
    throw_errno("bind", errno,
                "(shm socket of rank " + std::to_string(rank()) +
                    ": is another process of this job already rank " + std::to_string(rank()) +
                    "?)");
  }
  if (listen(listen_.get(), 128) != 0) throw_errno("listen", errno, "(shm device)");
}

std::string ShmDevice::socket_name(int r) const {
  return "tilewire-" + std::to_string(job_hash_) + "-" + std::to_string(r);
}

std::unique_ptr<Endpoint> ShmDevice::create_endpoint(CompletionQueue& cq, int peer,
                                                     const EndpointOptions& opts) {
  auto* scq = dynamic_cast<ShmCompletionQueue*>(&cq);
  if (scq == nullptr)
    throw Error("shm create_endpoint: the completion queue is not from a shm device");
  std::lock_guard lock(mu_);
  auto ep = std::make_unique<ShmEndpoint>(*this, *scq, peer, next_id_++, opts);
  endpoints_[ep->id()] = ep.get();
  return ep;
}

void ShmDevice::forget(ShmEndpoint* ep) noexcept {
  std::lock_guard lock(mu_);
  endpoints_.erase(ep->id());
}

std::shared_ptr<PeerArena> ShmDevice::map_peer(int r, const ShmHello& h, UniqueFd fd) {
  std::lock_guard lock(mu_);
  if (auto it = peers_.find(r); it != peers_.end()) {
    if (auto p = it->second.lock(); p && p->owner_base == h.arena_base) return p;
  }
  if (!fd) throw Error("shm handshake with rank " + std::to_string(r) + ": no arena descriptor");
  auto p = std::make_shared<PeerArena>();
  p->rank = r;
  p->capacity = h.arena_capacity;
  p->owner_base = h.arena_base;
  void* m = mmap(nullptr, h.arena_capacity, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_NORESERVE,
                 fd.get(), 0);
  if (m == MAP_FAILED) throw_errno("mmap", errno, "(arena of rank " + std::to_string(r) + ")");
  p->base = static_cast<std::byte*>(m);
  if (p->header()->magic != kArenaMagic || p->header()->version != kLayoutVersion) {
    throw Error("shm: arena of rank " + std::to_string(r) + " has another layout version");
  }
  peers_[r] = p;
  return p;
}

void ShmDevice::serve_one() {
  UniqueFd conn(accept4(listen_.get(), nullptr, nullptr, SOCK_CLOEXEC));
  if (!conn) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return;
    throw_errno("accept4", errno, "(shm device of rank " + std::to_string(rank()) + ")");
  }
  ucred cred{};
  socklen_t clen = sizeof(cred);
  if (getsockopt(conn.get(), SOL_SOCKET, SO_PEERCRED, &cred, &clen) != 0 || cred.uid != getuid()) {
    return;  // another user's process: drop it unanswered
  }
  ShmHello h{};
  UniqueFd fds[2];
  if (!recv_hello(conn.get(), h, fds, Deadline::after(std::chrono::seconds(5)), -1)) return;
  ShmHello reply{};
  reply.magic = kHelloMagic;
  reply.version = kLayoutVersion;
  reply.job_hash = job_hash_;
  reply.from_rank = rank();
  ShmEndpoint* ep = nullptr;
  if (h.magic != kHelloMagic || h.version != kLayoutVersion || h.job_hash != job_hash_) {
    reply.status = EPERM;  // wrong job: refuse
  } else {
    std::lock_guard lock(mu_);
    auto it = endpoints_.find(h.to_endpoint);
    if (it == endpoints_.end() || it->second->connected() || it->second->peer() != h.from_rank) {
      reply.status = ENOENT;
    } else {
      ep = it->second;
    }
  }
  if (ep == nullptr) {
    send_hello(conn.get(), reply, -1, -1, h.from_rank);
    return;
  }
  reply = ep->hello(h.from_endpoint);
  auto arena = map_peer(h.from_rank, h, std::move(fds[0]));
  send_hello(conn.get(), reply, arena_.fd(), ep->cq_eventfd(), h.from_rank);
  ep->complete(h, std::move(arena), std::move(fds[1]), std::move(conn));
}

void ShmDevice::connect(ShmEndpoint& ep, const ShmAddress& addr) {
  const std::string who = "rank " + std::to_string(addr.rank);
  if (addr.magic != kHelloMagic)
    throw Error("shm connect to " + who + ": not a shm endpoint address");
  if (addr.job_hash != job_hash_) {
    throw Error("shm connect to " + who + ": the address is from another job (TW_JOB_KEY differs)");
  }
  if (addr.rank != ep.peer()) {
    throw Error("shm connect: address is of rank " + std::to_string(addr.rank) +
                ", endpoint was created for rank " + std::to_string(ep.peer()));
  }
  const Deadline deadline = Deadline::after(kConnectTimeout);
  const bool client = std::pair(rank(), ep.id()) < std::pair(addr.rank, addr.endpoint_id);
  UniqueFd sock;
  if (client && !ep.connected()) {
    sock.reset(::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0));
    if (!sock) throw_errno("socket(AF_UNIX)", errno);
    socklen_t len = 0;
    const sockaddr_un a = abstract_addr(socket_name(addr.rank), len);
    while (::connect(sock.get(), reinterpret_cast<const sockaddr*>(&a), len) != 0) {
      // The peer may not have bound yet, or its backlog is full: retry until the deadline.
      if ((errno != ECONNREFUSED && errno != ENOENT && errno != EAGAIN) || deadline.expired()) {
        throw_errno("connect", errno, "(shm socket of " + who + ")");
      }
      serve_one();
      usleep(1000);
    }
    send_hello(sock.get(), ep.hello(addr.endpoint_id), arena_.fd(), ep.cq_eventfd(), addr.rank);
  }
  // Serve incoming hellos (ours may come from ourselves) until ep is connected.
  while (!ep.connected()) {
    std::vector<pollfd> p{{listen_.get(), POLLIN, 0}};
    if (sock) p.push_back({sock.get(), POLLIN, 0});
    // In liveness slices: a peer that died meanwhile is named within one.
    const int slice = static_cast<int>(kLivenessSlice.count());
    const int r = ::poll(p.data(), p.size(), std::min(deadline.poll_timeout_ms(), slice));
    if (r < 0 && errno != EINTR) throw_errno("poll", errno, "(shm connect to " + who + ")");
    if (const PeerWatch* live = ep.liveness();
        r == 0 && live != nullptr && live->is_lost(addr.rank))
      throw Error("shm connect to " + who + ": peer lost: " + live->lost_reason(addr.rank));
    if (r == 0 && deadline.expired()) {
      throw Error("shm connect to " + who + ": no answer within " +
                  std::to_string(kConnectTimeout.count()) + " s (did the peer call connect?)");
    }
    if ((p[0].revents & POLLIN) != 0) serve_one();
    if (sock && p.size() > 1 && p[1].revents != 0) {
      ShmHello reply{};
      UniqueFd fds[2];
      recv_hello(sock.get(), reply, fds, deadline, addr.rank);
      if (reply.status != 0) {
        throw Error("shm connect to " + who + ": refused (" +
                    (reply.status == EPERM ? std::string("wrong job key")
                                           : std::string("no such endpoint waiting")) +
                    ")");
      }
      auto arena = map_peer(addr.rank, reply, std::move(fds[0]));
      ep.complete(reply, std::move(arena), std::move(fds[1]), std::move(sock));
      break;  // connected: the socket is the endpoint's now
    }
  }
}

std::unique_ptr<Device> open_shm_device(const DeviceOptions& options) {
  return std::make_unique<ShmDevice>(options);
}

}  // namespace tw::verbs::detail
