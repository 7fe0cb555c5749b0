// The shm backend: ranks on one host. Each rank's remotely writable memory is
// one memfd arena; a peer maps it (the descriptor travels over an abstract
// Unix socket with SCM_RIGHTS, so nothing appears in the file system), and a
// write is a memcpy into that mapping followed by a completion record pushed
// into the receiver's completion ring with release ordering: the immediate is
// never seen before the data. A sleeping receiver is woken through its
// eventfd; a peer that dies is seen as a hang-up on the endpoint's socket.
#include <fcntl.h>
#include <linux/membarrier.h>
#include <poll.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/un.h>
#include <unistd.h>
#include <xmmintrin.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "backends.hpp"
#include "shm_layout.hpp"
#include "tilewire/verbs/device.hpp"
#include "unique_fd.hpp"

namespace tw::verbs::detail {
namespace {

constexpr std::uint32_t kHelloMagic = 0x54574845;  // "TWHE"
constexpr std::size_t kPage = 4096;
// Arena address space reserved per rank. Pages cost nothing until touched
// (MAP_NORESERVE, sparse memfd); 8 GiB covers a 4K RGBA32F frame many times.
// Override with TW_SHM_ARENA_BYTES.
constexpr std::uint64_t kDefaultArenaBytes = 8ULL << 30;
// How long one endpoint handshake may take (both peers must call connect).
constexpr std::chrono::seconds kConnectTimeout{60};

std::size_t round_up(std::size_t n, std::size_t to) {
  return (n + to - 1) / to * to;
}

std::uint64_t arena_bytes_from_env() {
  const char* v = std::getenv("TW_SHM_ARENA_BYTES");
  if (v == nullptr || *v == '\0') return kDefaultArenaBytes;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 0);
  if (end == v || *end != '\0' || n < (1U << 20)) {
    throw Error(std::string("TW_SHM_ARENA_BYTES='") + v + "' is not a byte count >= 1 MiB");
  }
  return round_up(n, kPage);
}

// Copies from this size up are fenced (see post_one).
constexpr std::size_t kOrderedCopyBytes = std::size_t{64} * 1024;

// How long a wait yields its core between polls before it blocks: 1 ms is
// about ten scheduler wakeups on this class of VM. TW_YIELD_NS; 0 disables.
constexpr std::int64_t kDefaultYieldNs = 1'000'000;
std::int64_t yield_ns_from_env() noexcept {
  const char* v = std::getenv("TW_YIELD_NS");
  if (v == nullptr || *v == '\0') return kDefaultYieldNs;
  char* end = nullptr;
  const long long n = std::strtoll(v, &end, 10);
  return end != v && n >= 0 ? n : kDefaultYieldNs;
}

// The sleep handshake is Dekker's: the producer stores the completion then
// loads `armed`, the consumer stores `armed` then loads the ring, and each
// needs a full fence between its store and its load, or both can miss. The
// producer runs per message, the consumer only on its way to sleep, so the
// fence is asymmetric (as liburcu's and folly's): the consumer's side is
// membarrier(GLOBAL_EXPEDITED), a full barrier on every CPU that runs a
// registered process, and the producer's side is then only a compiler
// barrier. The mfence it replaces waited for the completion's cache line
// to be taken from the spinning consumer: 60% of post() at N = 2 (perf).
bool asymmetric_fence_ready() noexcept {
  static const bool ready = [] {
    const long q = syscall(__NR_membarrier, MEMBARRIER_CMD_QUERY, 0, 0);
    return q >= 0 && (q & MEMBARRIER_CMD_GLOBAL_EXPEDITED) != 0 &&
           syscall(__NR_membarrier, MEMBARRIER_CMD_REGISTER_GLOBAL_EXPEDITED, 0, 0) == 0;
  }();
  return ready;
}

// The consumer's side; false if the heavy barrier failed (a plain fence then).
bool heavy_fence() noexcept {
  if (syscall(__NR_membarrier, MEMBARRIER_CMD_GLOBAL_EXPEDITED, 0, 0) == 0) return true;
  std::atomic_thread_fence(std::memory_order_seq_cst);
  return false;
}

// Wakes a consumer that armed its eventfd.
void notify(RingHeader* ring, int eventfd) noexcept {
  if (ring->producers_fence.load(std::memory_order_relaxed) != 0 || !asymmetric_fence_ready())
    std::atomic_thread_fence(std::memory_order_seq_cst);
  else
    std::atomic_signal_fence(std::memory_order_seq_cst);
  if (ring->armed.load(std::memory_order_relaxed) != 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(eventfd, &one, sizeof(one));
  }
}

// ---- the arena -------------------------------------------------------------

class Arena {
 public:
  Arena() : capacity_(arena_bytes_from_env()) {
    fd_.reset(memfd_create("tilewire-arena", MFD_CLOEXEC));
    if (!fd_) throw_errno("memfd_create", errno, "(shm arena)");
    if (ftruncate(fd_.get(), static_cast<off_t>(capacity_)) != 0) {
      throw_errno("ftruncate", errno, "(shm arena of " + std::to_string(capacity_) + " bytes)");
    }
    void* p =
        mmap(nullptr, capacity_, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_NORESERVE, fd_.get(), 0);
    if (p == MAP_FAILED) throw_errno("mmap", errno, "(shm arena)");
    base_ = static_cast<std::byte*>(p);
    header()->magic = kArenaMagic;
    header()->version = kLayoutVersion;
    header()->capacity = capacity_;
    free_[kArenaHeaderBytes] = capacity_ - kArenaHeaderBytes;
  }
  ~Arena() { munmap(base_, capacity_); }
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;

  ArenaHeader* header() const noexcept { return reinterpret_cast<ArenaHeader*>(base_); }
  std::byte* base() const noexcept { return base_; }
  std::uint64_t capacity() const noexcept { return capacity_; }
  int fd() const noexcept { return fd_.get(); }

  // First fit over page-rounded ranges; setup path.
  std::uint64_t allocate(std::size_t bytes) {
    const std::size_t want = round_up(std::max<std::size_t>(bytes, 1), kPage);
    std::lock_guard lock(mu_);
    for (auto it = free_.begin(); it != free_.end(); ++it) {
      if (it->second < want) continue;
      const std::uint64_t off = it->first;
      const std::uint64_t left = it->second - want;
      free_.erase(it);
      if (left > 0) free_[off + want] = left;
      return off;
    }
    throw Error("shm arena exhausted: " + std::to_string(bytes) + " bytes asked, arena is " +
                std::to_string(capacity_) + " bytes (raise TW_SHM_ARENA_BYTES)");
  }

  // Punching the hole gives the pages back and makes the range read as zero.
  void release(std::uint64_t off, std::size_t bytes) noexcept {
    const std::size_t len = round_up(std::max<std::size_t>(bytes, 1), kPage);
    fallocate(fd_.get(), FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, static_cast<off_t>(off),
              static_cast<off_t>(len));
    std::lock_guard lock(mu_);
    auto [it, inserted] = free_.emplace(off, len);
    if (!inserted) return;
    if (auto next = std::next(it); next != free_.end() && it->first + it->second == next->first) {
      it->second += next->second;
      free_.erase(next);
    }
    if (it != free_.begin()) {
      auto prev = std::prev(it);
      if (prev->first + prev->second == it->first) {
        prev->second += it->second;
        free_.erase(it);
      }
    }
  }

  std::uint32_t add_region(std::uint64_t off, std::uint64_t len) {
    std::lock_guard lock(mu_);
    for (std::uint32_t n = 0; n < kMaxRegions; ++n) {
      const std::uint32_t idx = (next_index_ + n) & kRegionIndexMask;
      if (idx == 0) continue;  // key 0 stays invalid
      RegionEntry& e = header()->regions[idx];
      if (e.rkey.load(std::memory_order_relaxed) != 0) continue;
      const std::uint32_t key = (++generation_ << 12) | idx;
      e.offset.store(off, std::memory_order_relaxed);
      e.length.store(len, std::memory_order_relaxed);
      e.rkey.store(key, std::memory_order_release);
      next_index_ = idx + 1;
      return key;
    }
    throw Error("shm: more than " + std::to_string(kMaxRegions - 1) + " memory regions");
  }
  void remove_region(std::uint32_t key) noexcept {
    header()->regions[key & kRegionIndexMask].rkey.store(0, std::memory_order_release);
  }

 private:
  std::uint64_t capacity_;
  UniqueFd fd_;
  std::byte* base_ = nullptr;
  std::mutex mu_;
  std::map<std::uint64_t, std::uint64_t> free_;  // offset -> bytes
  std::uint32_t next_index_ = 1;
  std::uint32_t generation_ = 0;
};

// An arena block that frees itself.
class ArenaBlock {
 public:
  ArenaBlock(Arena& arena, std::size_t bytes)
      : arena_(&arena), offset_(arena.allocate(bytes)), bytes_(bytes) {}
  ~ArenaBlock() { arena_->release(offset_, bytes_); }
  ArenaBlock(const ArenaBlock&) = delete;
  ArenaBlock& operator=(const ArenaBlock&) = delete;
  std::byte* data() const noexcept { return arena_->base() + offset_; }
  std::uint64_t offset() const noexcept { return offset_; }

 private:
  Arena* arena_;
  std::uint64_t offset_;
  std::size_t bytes_;
};

// A peer's arena as mapped here.
struct PeerArena {
  int rank = -1;
  std::byte* base = nullptr;  // our mapping
  std::uint64_t capacity = 0;
  std::uint64_t owner_base = 0;  // the owner's address of its byte 0
  PeerArena() = default;
  PeerArena(const PeerArena&) = delete;
  PeerArena& operator=(const PeerArena&) = delete;
  ~PeerArena() {
    if (base != nullptr) munmap(base, capacity);
  }
  ArenaHeader* header() const noexcept { return reinterpret_cast<ArenaHeader*>(base); }
};

// ---- memory regions --------------------------------------------------------

class ShmMemoryRegion final : public MemoryRegion {
 public:
  // Arena memory: remotely writable.
  ShmMemoryRegion(Arena& arena, std::size_t bytes, int owner)
      : ShmMemoryRegion(std::make_unique<ArenaBlock>(arena, bytes), arena, bytes, owner) {}
  // Caller memory: a write source only.
  ShmMemoryRegion(void* data, std::size_t bytes)
      : MemoryRegion(static_cast<std::byte*>(data), bytes, 0) {}
  ~ShmMemoryRegion() override {
    if (arena_ != nullptr) arena_->remove_region(rkey_);
  }
  RemoteBuffer remote() const override {
    if (arena_ == nullptr) {
      throw Error(
          "shm: caller memory registered with register_memory() cannot be a remote target; "
          "use Device::allocate() for memory peers write into");
    }
    return RemoteBuffer{reinterpret_cast<std::uint64_t>(data()), size(), rkey_, owner_};
  }

 private:
  ShmMemoryRegion(std::unique_ptr<ArenaBlock> block, Arena& arena, std::size_t bytes, int owner)
      : MemoryRegion(block->data(), bytes, 0),
        block_(std::move(block)),
        arena_(&arena),
        rkey_(arena.add_region(block_->offset(), bytes)),
        owner_(owner) {}
  std::unique_ptr<ArenaBlock> block_;
  Arena* arena_ = nullptr;
  std::uint32_t rkey_ = 0;
  int owner_ = -1;
};

class ShmDevice;
class ShmEndpoint;

// ---- completion queue ------------------------------------------------------

class ShmCompletionQueue final : public CompletionQueue {
 public:
  ShmCompletionQueue(Arena& arena, int depth)
      : capacity_(std::bit_ceil(static_cast<std::uint32_t>(std::max(depth, 16)))),
        block_(arena, ring_bytes(capacity_)),
        ring_(reinterpret_cast<RingHeader*>(block_.data())) {
    ring_init(ring_, capacity_, !asymmetric_fence_ready());
    eventfd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!eventfd_) throw_errno("eventfd", errno, "(shm completion queue)");
    pollfds_.push_back({eventfd_.get(), POLLIN, 0});
  }

  int poll(std::span<Completion> out) noexcept override;

  int wait(std::span<Completion> out, Deadline deadline) noexcept override;

  RingHeader* ring() const noexcept { return ring_; }
  std::uint64_t ring_offset() const noexcept { return block_.offset(); }
  int eventfd() const noexcept { return eventfd_.get(); }

  // Local completions (our own signaled writes, lost peers).
  bool push_local(const Completion& c) noexcept { return ring_push(ring_, c, local_head_seen_); }

  void attach(ShmEndpoint* ep);
  void detach(ShmEndpoint* ep) noexcept;

 private:
  void check_peers() noexcept;

  std::uint32_t capacity_;
  ArenaBlock block_;
  RingHeader* ring_;
  UniqueFd eventfd_;
  std::mutex attach_mu_;  // setup path: endpoints attach while the owner may not wait
  std::vector<ShmEndpoint*> endpoints_;
  std::vector<pollfd> pollfds_;      // [0] eventfd, then one socket per connected endpoint
  std::vector<ShmEndpoint*> by_id_;  // endpoint id -> endpoint, for receive wr_ids
  std::uint64_t local_head_seen_ = 0;
  std::int64_t yield_ns_ = yield_ns_from_env();
};

// ---- endpoint --------------------------------------------------------------

struct ShmAddress {
  std::uint32_t magic;
  std::int32_t rank;
  std::uint64_t endpoint_id;
  std::uint64_t job_hash;
};
static_assert(sizeof(ShmAddress) == 24);

struct ShmHello {
  std::uint32_t magic;
  std::uint32_t version;
  std::uint64_t job_hash;
  std::int32_t from_rank;
  std::int32_t status;  // reply: 0 accepted, else an errno value
  std::uint64_t from_endpoint;
  std::uint64_t to_endpoint;
  std::uint64_t arena_base;  // sender's address of its arena byte 0
  std::uint64_t arena_capacity;
  std::uint64_t cq_ring_offset;    // sender's completion ring in its arena
  std::uint64_t recv_ring_offset;  // sender's posted-receive ring for this endpoint
};
static_assert(sizeof(ShmHello) == 72);

class ShmEndpoint final : public Endpoint {
 public:
  ShmEndpoint(ShmDevice& dev, ShmCompletionQueue& cq, int peer, std::uint64_t id,
              const EndpointOptions& opts);
  ~ShmEndpoint() override;

  std::vector<std::byte> address() const override;
  void connect(std::span<const std::byte> peer_address) override;
  Status post(std::span<const WorkRequest> requests) noexcept override;
  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override;

  std::uint64_t id() const noexcept { return id_; }
  bool connected() const noexcept { return socket_.get() >= 0; }
  int socket() const noexcept { return socket_.get(); }
  int cq_eventfd() const noexcept { return cq_.eventfd(); }
  // Called by the device when the peer's hello (or reply) arrives.
  void complete(const ShmHello& peer, std::shared_ptr<PeerArena> arena, UniqueFd peer_eventfd,
                UniqueFd socket);
  ShmHello hello(std::uint64_t to_endpoint) const noexcept;
  // Called by the completion queue on a hang-up; true the first time.
  bool mark_lost() noexcept { return !lost_.exchange(true); }
  // The wr_id of the oldest unconsumed receive (receives complete in order).
  std::uint64_t take_wr_id() noexcept { return wr_ids_[wr_ids_taken_++ & (recv_capacity_ - 1)]; }

 private:
  Status post_one(const WorkRequest& wr) noexcept;
  std::byte* translate(const RemoteBuffer& dst, std::uint64_t offset, std::size_t len,
                       Status& st) const noexcept;
  Status deliver(const Completion& c) noexcept;

  ShmDevice& dev_;
  ShmCompletionQueue& cq_;
  std::uint64_t id_;
  std::uint32_t recv_capacity_;
  ArenaBlock recv_block_;
  RecvRing* recv_ring_;
  // Set by complete(), read-only afterwards.
  std::shared_ptr<PeerArena> peer_arena_;
  RingHeader* peer_cq_ = nullptr;
  RecvRing* peer_recv_ = nullptr;
  UniqueFd peer_eventfd_;
  UniqueFd socket_;
  std::uint64_t peer_endpoint_ = 0;
  std::atomic<bool> lost_{false};
  // Cached counters of the posted-receive rings (see post_one, post_recv).
  std::uint64_t peer_posted_ = 0;        // peer's posted count as last read
  std::uint64_t peer_consumed_ = 0;      // how many of the peer's receives we used
  std::uint64_t consumed_seen_ = 0;      // our ring's consumed count as last read
  std::uint64_t peer_cq_head_seen_ = 0;  // the peer completion ring's head as last read
  std::vector<std::uint64_t> wr_ids_;    // wr_ids of our posted receives, in order
  std::uint64_t wr_ids_taken_ = 0;
};

// ---- device ----------------------------------------------------------------

class ShmDevice final : public Device {
 public:
  explicit ShmDevice(DeviceOptions opts);
  Transport transport() const noexcept override { return Transport::shm; }
  std::string name() const override { return "shm"; }
  std::string describe() const override {
    return "shm (memfd arena " + std::to_string(arena_.capacity() >> 20) + " MiB reserved, rank " +
           std::to_string(rank()) + ")";
  }
  DeviceLimits limits() const noexcept override {
    return DeviceLimits{static_cast<std::size_t>(arena_.capacity()), 0, 0};
  }
  std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) override {
    return std::make_unique<ShmMemoryRegion>(arena_, bytes, rank());
  }
  std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) override {
    if (data == nullptr && bytes > 0) throw Error("shm register_memory: null buffer");
    return std::make_unique<ShmMemoryRegion>(data, bytes);
  }
  std::unique_ptr<CompletionQueue> create_completion_queue(int depth) override {
    return std::make_unique<ShmCompletionQueue>(arena_, depth);
  }
  std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                            const EndpointOptions& opts) override;

  Arena& arena() noexcept { return arena_; }
  std::uint64_t job_hash() const noexcept { return job_hash_; }
  void forget(ShmEndpoint* ep) noexcept;
  // Connects `ep` to the peer at `addr`: as the client when our (rank, id)
  // is the smaller, else by serving incoming hellos until ep's arrives.
  void connect(ShmEndpoint& ep, const ShmAddress& addr);

 private:
  std::string socket_name(int rank) const;
  void serve_one();  // accept one connection and answer its hello
  std::shared_ptr<PeerArena> map_peer(int rank, const ShmHello& h, UniqueFd fd);

  Arena arena_;
  std::uint64_t job_hash_;
  std::string job_key_;
  UniqueFd listen_;
  std::mutex mu_;
  std::map<std::uint64_t, ShmEndpoint*> endpoints_;
  std::map<int, std::weak_ptr<PeerArena>> peers_;
  std::uint64_t next_id_ = 1;
};

// ---- socket helpers --------------------------------------------------------

sockaddr_un abstract_addr(const std::string& name, socklen_t& len) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (name.size() + 1 > sizeof(a.sun_path)) throw Error("shm: socket name too long: " + name);
  a.sun_path[0] = '\0';  // abstract namespace: no file system entry
  std::memcpy(a.sun_path + 1, name.data(), name.size());
  len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
  return a;
}

void send_hello(int sock, const ShmHello& h, int fd_a, int fd_b, int peer) {
  msghdr msg{};
  iovec iov{const_cast<ShmHello*>(&h), sizeof(h)};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))] = {};
  if (fd_a >= 0) {
    msg.msg_control = control;
    msg.msg_controllen = sizeof(control);
    cmsghdr* cm = CMSG_FIRSTHDR(&msg);
    cm->cmsg_level = SOL_SOCKET;
    cm->cmsg_type = SCM_RIGHTS;
    cm->cmsg_len = CMSG_LEN(2 * sizeof(int));
    const int fds[2] = {fd_a, fd_b};
    std::memcpy(CMSG_DATA(cm), fds, sizeof(fds));
  }
  if (sendmsg(sock, &msg, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof(h))) {
    throw_errno("sendmsg", errno, "(shm handshake with rank " + std::to_string(peer) + ")");
  }
}

// Receives one hello with up to two descriptors; waits until `deadline`.
bool recv_hello(int sock, ShmHello& h, UniqueFd fds[2], Deadline deadline, int peer) {
  pollfd p{sock, POLLIN, 0};
  for (;;) {
    const int r = ::poll(&p, 1, deadline.poll_timeout_ms());
    if (r > 0) break;
    if (r == 0) return false;
    if (errno != EINTR) throw_errno("poll", errno, "(shm handshake)");
  }
  msghdr msg{};
  iovec iov{&h, sizeof(h)};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))] = {};
  msg.msg_control = control;
  msg.msg_controllen = sizeof(control);
  const ssize_t n = recvmsg(sock, &msg, MSG_CMSG_CLOEXEC);
  if (n != static_cast<ssize_t>(sizeof(h))) {
    throw Error("shm handshake with rank " + std::to_string(peer) +
                ": connection closed or short message (" + std::to_string(n) + " bytes)");
  }
  for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm != nullptr; cm = CMSG_NXTHDR(&msg, cm)) {
    if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_RIGHTS) {
      const std::size_t count = (cm->cmsg_len - CMSG_LEN(0)) / sizeof(int);
      int got[2] = {-1, -1};
      std::memcpy(got, CMSG_DATA(cm), std::min<std::size_t>(count, 2) * sizeof(int));
      for (std::size_t i = 0; i < 2; ++i)
        fds[i].reset(got[i]);
    }
  }
  return true;
}

// ---- implementations -------------------------------------------------------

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
    const int r = ::poll(p.data(), p.size(), deadline.poll_timeout_ms());
    if (r < 0 && errno != EINTR) throw_errno("poll", errno, "(shm connect to " + who + ")");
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
    }
  }
}

ShmEndpoint::ShmEndpoint(ShmDevice& dev, ShmCompletionQueue& cq, int peer, std::uint64_t id,
                         const EndpointOptions& opts)
    : Endpoint(peer),
      dev_(dev),
      cq_(cq),
      id_(id),
      recv_capacity_(std::bit_ceil(std::max<std::uint32_t>(opts.recv_depth, 1))),
      recv_block_(dev.arena(), recv_ring_bytes(recv_capacity_)),
      recv_ring_(reinterpret_cast<RecvRing*>(recv_block_.data())) {
  recv_ring_->posted.store(0, std::memory_order_relaxed);
  recv_ring_->consumed.store(0, std::memory_order_relaxed);
  recv_ring_->capacity = recv_capacity_;
  wr_ids_.resize(recv_capacity_);
}

ShmEndpoint::~ShmEndpoint() {
  cq_.detach(this);
  dev_.forget(this);
}

std::vector<std::byte> ShmEndpoint::address() const {
  const ShmAddress a{kHelloMagic, dev_.rank(), id_, dev_.job_hash()};
  std::vector<std::byte> out(sizeof(a));
  std::memcpy(out.data(), &a, sizeof(a));
  return out;
}

ShmHello ShmEndpoint::hello(std::uint64_t to_endpoint) const noexcept {
  ShmHello h{};
  h.magic = kHelloMagic;
  h.version = kLayoutVersion;
  h.job_hash = dev_.job_hash();
  h.from_rank = dev_.rank();
  h.from_endpoint = id_;
  h.to_endpoint = to_endpoint;
  h.arena_base = reinterpret_cast<std::uint64_t>(dev_.arena().base());
  h.arena_capacity = dev_.arena().capacity();
  h.cq_ring_offset = cq_.ring_offset();
  h.recv_ring_offset = recv_block_.offset();
  return h;
}

void ShmEndpoint::connect(std::span<const std::byte> peer_address) {
  if (peer_address.size() != sizeof(ShmAddress)) {
    throw Error("shm connect to rank " + std::to_string(peer()) + ": address of " +
                std::to_string(peer_address.size()) + " bytes is not a shm endpoint address");
  }
  ShmAddress a{};
  std::memcpy(&a, peer_address.data(), sizeof(a));
  dev_.connect(*this, a);
  if (peer_endpoint_ != a.endpoint_id) {
    throw Error("shm connect to rank " + std::to_string(peer()) +
                ": connected by another endpoint of that rank than the address names");
  }
}

void ShmEndpoint::complete(const ShmHello& peer_hello, std::shared_ptr<PeerArena> arena,
                           UniqueFd peer_eventfd, UniqueFd socket) {
  if (!peer_eventfd) {
    // The second descriptor is the eventfd of the peer's completion queue:
    // without it we could not wake a peer that sleeps.
    throw Error("shm handshake with rank " + std::to_string(peer()) + ": no eventfd received");
  }
  peer_arena_ = std::move(arena);
  peer_cq_ = reinterpret_cast<RingHeader*>(peer_arena_->base + peer_hello.cq_ring_offset);
  peer_recv_ = reinterpret_cast<RecvRing*>(peer_arena_->base + peer_hello.recv_ring_offset);
  peer_eventfd_ = std::move(peer_eventfd);
  peer_endpoint_ = peer_hello.from_endpoint;
  socket_ = std::move(socket);
  cq_.attach(this);
}

std::byte* ShmEndpoint::translate(const RemoteBuffer& dst, std::uint64_t offset, std::size_t len,
                                  Status& st) const noexcept {
  const RegionEntry& e = peer_arena_->header()->regions[dst.rkey & kRegionIndexMask];
  if (dst.rkey == 0 || e.rkey.load(std::memory_order_acquire) != dst.rkey) {
    st = Status::bad_key;
    return nullptr;
  }
  const std::uint64_t at = dst.addr + offset - peer_arena_->owner_base;
  const std::uint64_t lo = e.offset.load(std::memory_order_relaxed);
  const std::uint64_t hi = lo + e.length.load(std::memory_order_relaxed);
  if (dst.addr < peer_arena_->owner_base || at < lo || at > hi || len > hi - at) {
    st = Status::out_of_range;
    return nullptr;
  }
  st = Status::ok;
  return peer_arena_->base + at;
}

Status ShmEndpoint::deliver(const Completion& c) noexcept {
  if (!ring_push(peer_cq_, c, peer_cq_head_seen_)) return Status::error;
  notify(peer_cq_, peer_eventfd_.get());
  return Status::ok;
}

Status ShmEndpoint::post_one(const WorkRequest& wr) noexcept {
  if (const Status st = check_bounds(wr); st != Status::ok) return st;
  const std::byte* src = wr.length > 0 ? wr.src->data() + wr.src_offset : nullptr;
  RecvEntry recv{};
  const bool needs_recv = wr.op != WorkOp::write;
  std::uint64_t consumed = 0;
  if (needs_recv) {
    // Only this endpoint advances `consumed`; `posted` is re-read only when
    // the receives we already know of are used up, so the peer's counter
    // line does not bounce on every message.
    consumed = peer_consumed_;
    if (peer_posted_ == consumed) {
      peer_posted_ = peer_recv_->posted.load(std::memory_order_acquire);
      if (peer_posted_ == consumed) return Status::no_receive;
    }
    if (wr.op == WorkOp::send)
      recv = recv_entries(peer_recv_)[consumed & (peer_recv_->capacity - 1)];
  }
  if (wr.op == WorkOp::send) {
    if (wr.length > recv.length) return Status::too_large;
    if (wr.length > 0) {
      std::memcpy(peer_arena_->base + (recv.addr - peer_arena_->owner_base), src, wr.length);
    }
  } else {
    Status st = Status::ok;
    std::byte* dst = translate(wr.dst, wr.dst_offset, wr.length, st);
    if (st != Status::ok) return st;
    if (wr.length > 0) std::memcpy(dst, src, wr.length);
  }
  // Large copies may use non-temporal stores, which x86 does not order with
  // later stores: fence them, or the completion below (a plain store) could
  // be seen before the data it announces.
  if (wr.length >= kOrderedCopyBytes) _mm_sfence();
  if (needs_recv) {
    Completion c;
    c.wr_id = peer_endpoint_;  // the receiver swaps in the receive's own wr_id
    c.byte_len = static_cast<std::uint32_t>(wr.length);
    c.peer = dev_.rank();
    c.opcode = wr.op == WorkOp::send ? Opcode::recv : Opcode::recv_rdma_with_imm;
    c.imm = wr.imm;
    c.has_imm = wr.op == WorkOp::write_with_imm;
    // Release the receive before the completion is visible: the owner may
    // repost the moment it sees the completion. A full completion ring is an
    // overrun of the peer's queue (fatal on verbs too).
    peer_consumed_ = consumed + 1;
    peer_recv_->consumed.store(consumed + 1, std::memory_order_release);
    if (const Status st = deliver(c); st != Status::ok) return Status::error;
  }
  if (wr.signaled) {
    Completion c;
    c.wr_id = wr.wr_id;
    c.peer = peer();
    c.opcode = wr.op == WorkOp::write  ? Opcode::write
               : wr.op == WorkOp::send ? Opcode::send
                                       : Opcode::write_with_imm;
    if (!cq_.push_local(c)) return Status::error;  // our own ring overran: size the queue up
  }
  return Status::ok;
}

Status ShmEndpoint::post(std::span<const WorkRequest> requests) noexcept {
  if (!connected()) return Status::error;
  if (lost_.load(std::memory_order_relaxed)) return Status::peer_lost;
  for (const WorkRequest& wr : requests) {
    if (const Status st = post_one(wr); st != Status::ok) return st;
  }
  return Status::ok;
}

Status ShmEndpoint::post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                              std::size_t length) noexcept {
  RecvEntry e{0, 0, 0};
  if (length > 0) {
    if (buffer == nullptr || offset > buffer->size() || length > buffer->size() - offset) {
      return Status::out_of_range;
    }
    if (buffer->data() < dev_.arena().base() ||
        buffer->data() + buffer->size() > dev_.arena().base() + dev_.arena().capacity()) {
      return Status::out_of_range;  // a receive buffer must be Device::allocate() memory
    }
    e.addr = reinterpret_cast<std::uint64_t>(buffer->data() + offset);
    e.length = length;
  }
  // `consumed_seen_` lags the peer's counter; re-read it only when the ring
  // looks full by the old value.
  const std::uint64_t posted = recv_ring_->posted.load(std::memory_order_relaxed);
  if (posted - consumed_seen_ >= recv_capacity_) {
    consumed_seen_ = recv_ring_->consumed.load(std::memory_order_acquire);
    if (posted - consumed_seen_ >= recv_capacity_) return Status::busy;
  }
  recv_entries(recv_ring_)[posted & (recv_capacity_ - 1)] = e;
  wr_ids_[posted & (recv_capacity_ - 1)] = wr_id;
  recv_ring_->posted.store(posted + 1, std::memory_order_release);
  return Status::ok;
}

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
  endpoints_.push_back(ep);
  pollfds_.push_back({ep->socket(), POLLIN, 0});
}

void ShmCompletionQueue::detach(ShmEndpoint* ep) noexcept {
  std::lock_guard lock(attach_mu_);
  if (ep->id() < by_id_.size()) by_id_[ep->id()] = nullptr;
  for (std::size_t i = 0; i < endpoints_.size(); ++i) {
    if (endpoints_[i] == ep) {
      endpoints_.erase(endpoints_.begin() + static_cast<std::ptrdiff_t>(i));
      pollfds_.erase(pollfds_.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      return;
    }
  }
}

// A socket that polls readable or hung up means the peer closed it: its
// process exited or died (the protocol sends nothing after the handshake).
void ShmCompletionQueue::check_peers() noexcept {
  for (std::size_t i = 1; i < pollfds_.size(); ++i) {
    if ((pollfds_[i].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
    pollfds_[i].fd = -1;  // poll(2) skips negative descriptors: report once
    ShmEndpoint* ep = endpoints_[i - 1];
    if (!ep->mark_lost()) continue;
    Completion c;
    c.peer = ep->peer();
    c.opcode = Opcode::error;
    c.status = Status::peer_lost;
    c.detail = EPIPE;
    c.detail_kind = DetailKind::errno_value;
    push_local(c);
  }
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
    int r = 0;
    {
      std::lock_guard lock(attach_mu_);
      r = ::poll(pollfds_.data(), pollfds_.size(), timeout);
      if (r > 0) {
        std::uint64_t v = 0;
        [[maybe_unused]] const ssize_t got = ::read(eventfd_.get(), &v, sizeof(v));
        check_peers();
      }
    }
    ring_->armed.store(0, std::memory_order_relaxed);
    if (const int n = poll(out); n > 0) return n;
    if (timeout == 0 || deadline.expired()) return 0;
  }
}

}  // namespace

std::uint64_t job_key_hash(std::string_view key) noexcept {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char ch : key) {
    h ^= static_cast<unsigned char>(ch);
    h *= 1099511628211ULL;
  }
  return h;
}

std::unique_ptr<Device> open_shm_device(const DeviceOptions& options) {
  return std::make_unique<ShmDevice>(options);
}

}  // namespace tw::verbs::detail
