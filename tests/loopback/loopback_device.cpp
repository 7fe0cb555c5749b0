// The loopback backend: the ranks of a job as threads of one process, joined
// by a Fabric (one per job key) that holds every rank's remotely writable
// regions and endpoints, and the faults to inject. One lock per post keeps
// it simple and orders every write before the completion that announces
// it, exactly as an RC queue pair promises.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include <unistd.h>

#include "tilewire/testing/loopback.hpp"
#include "tilewire/verbs/detail/loop_hook.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::verbs::detail {
namespace {

constexpr std::uint32_t kLoopMagic = 0x54574c50;  // "TWLP"
constexpr std::size_t kPage = 4096;

class LoopCompletionQueue;
class LoopEndpoint;

struct Region {
  std::byte* base = nullptr;
  std::size_t length = 0;
  int owner = -1;
};

// Everything the ranks of one job share. `mu` guards all of it.
struct Fabric {
  std::mutex mu;
  std::unordered_map<std::uint32_t, Region> regions;
  std::uint32_t next_key = 1;
  std::unordered_map<std::uint64_t, LoopEndpoint*> endpoints;
  std::uint64_t next_endpoint = 1;
  std::vector<loopback::Fault> faults;
  std::map<std::pair<int, int>, std::uint64_t> sent;  // messages per (from, to)
  std::set<int> dead;
  loopback::FaultStats stats;

  void kill_locked(int rank);
};

// Fabrics by job key. They outlive their devices until reset(), so faults
// can be injected before any rank opens its device. The registry itself is
// never destroyed: a caller's static object may close its devices and reset
// its fabric from a static destructor, and the order in which statics of
// different files are destroyed is unspecified (a fuzz target's did, after
// this file's map had gone).
struct Registry {
  std::mutex mu;
  std::map<std::string, std::shared_ptr<Fabric>, std::less<>> fabrics;
};

Registry& registry() {
  static Registry* const r = new Registry;  // NOLINT(cppcoreguidelines-owning-memory): see above
  return *r;
}

std::shared_ptr<Fabric> fabric_of(std::string_view job_key) {
  Registry& reg = registry();
  std::lock_guard lock(reg.mu);
  auto it = reg.fabrics.find(job_key);
  if (it == reg.fabrics.end()) it = reg.fabrics.emplace(job_key, std::make_shared<Fabric>()).first;
  return it->second;
}

// Copies into a peer's memory. Small aligned writes (credit words, barrier
// counts, records) go word by word as relaxed atomics: the owner may read
// such a word with an atomic load while a newer value arrives, which is a
// race in C++ (and under TSan) only if the write is a plain memcpy.
void copy_in(std::byte* dst, const std::byte* src, std::size_t n) noexcept {
  if (n <= 64 && n % 8 == 0 && reinterpret_cast<std::uintptr_t>(dst) % 8 == 0) {
    for (std::size_t i = 0; i < n; i += 8) {
      std::uint64_t w;
      std::memcpy(&w, src + i, 8);
      std::atomic_ref<std::uint64_t>(*reinterpret_cast<std::uint64_t*>(dst + i))
          .store(w, std::memory_order_relaxed);
    }
    return;
  }
  if (n > 0) std::memcpy(dst, src, n);
}

class LoopMemoryRegion final : public MemoryRegion {
 public:
  // Fabric memory: remotely writable.
  LoopMemoryRegion(std::shared_ptr<Fabric> fabric, std::byte* data, std::size_t bytes, int owner)
      : MemoryRegion(data, bytes, 0), fabric_(std::move(fabric)), owner_(owner) {
    std::lock_guard lock(fabric_->mu);
    rkey_ = fabric_->next_key++;
    fabric_->regions[rkey_] = Region{data, bytes, owner};
  }
  // Caller memory: a write source only (as on shm).
  LoopMemoryRegion(void* data, std::size_t bytes)
      : MemoryRegion(static_cast<std::byte*>(data), bytes, 0) {}
  ~LoopMemoryRegion() override {
    if (!fabric_) return;
    {
      std::lock_guard lock(fabric_->mu);
      fabric_->regions.erase(rkey_);
    }
    std::free(data());
  }
  RemoteBuffer remote() const override {
    if (!fabric_)
      throw Error(
          "loop: caller memory registered with register_memory() cannot be a remote "
          "target; use Device::allocate() for memory peers write into");
    return RemoteBuffer{reinterpret_cast<std::uint64_t>(data()), size(), rkey_, owner_, 0, 0};
  }

 private:
  std::shared_ptr<Fabric> fabric_;
  std::uint32_t rkey_ = 0;
  int owner_ = -1;
};

class LoopCompletionQueue final : public CompletionQueue {
 public:
  int poll(std::span<Completion> out) noexcept override {
    std::lock_guard lock(mu_);
    release_due(now_ns());
    int n = 0;
    while (n < static_cast<int>(out.size()) && !ready_.empty()) {
      out[static_cast<std::size_t>(n++)] = ready_.front();
      ready_.pop_front();
    }
    return n;
  }

  int wait(std::span<Completion> out, Deadline deadline) noexcept override {
    if (const int n = spin(out); n > 0) return n;
    for (;;) {
      {
        // Every push notifies: wake, then work out the next due time again
        // (a delayed completion may have come in meanwhile).
        std::unique_lock lock(mu_);
        release_due(now_ns());
        if (ready_.empty()) {
          std::int64_t until = deadline.at_ns();
          if (!delayed_.empty()) until = std::min(until, delayed_.front().due);
          if (until == INT64_MAX)
            cv_.wait(lock);
          else
            cv_.wait_for(lock,
                         std::chrono::nanoseconds(std::max<std::int64_t>(0, until - now_ns())));
        }
      }
      if (const int n = poll(out); n > 0) return n;
      if (deadline.expired()) return 0;
    }
  }

  // Called by the fabric (its lock held): a completion now, or at `due`.
  // Nothing overtakes a delayed completion (an RC queue pair completes in
  // order), so a delay holds back everything queued after it.
  void push(const Completion& c, std::int64_t due = 0) {
    {
      std::lock_guard lock(mu_);
      if (!delayed_.empty()) due = std::max(due, delayed_.back().due);
      if (due == 0)
        ready_.push_back(c);
      else
        delayed_.push_back(Delayed{due, c});
    }
    cv_.notify_all();
  }

 private:
  struct Delayed {
    std::int64_t due;
    Completion c;
  };
  // Delayed completions that are due join the ready ones (dues never
  // decrease along delayed_, so this keeps posting order).
  void release_due(std::int64_t now) {
    std::size_t n = 0;
    while (n < delayed_.size() && delayed_[n].due <= now)
      ready_.push_back(delayed_[n++].c);
    delayed_.erase(delayed_.begin(), delayed_.begin() + static_cast<std::ptrdiff_t>(n));
  }

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Completion> ready_;
  std::vector<Delayed> delayed_;
};

// The process is part of the address: loop connects threads of one process,
// and an address from another process (-d loop under tw-run) must be
// refused at connect, not taken for a local endpoint with the same number.
struct LoopAddress {
  std::uint32_t magic;
  std::int32_t rank;
  std::uint32_t process;
  std::uint32_t endpoint;
};
static_assert(sizeof(LoopAddress) == 16);

class LoopEndpoint final : public Endpoint {
 public:
  LoopEndpoint(std::shared_ptr<Fabric> fabric, int rank, LoopCompletionQueue& cq, int peer,
               const EndpointOptions& opts)
      : Endpoint(peer),
        fabric_(std::move(fabric)),
        rank_(rank),
        cq_(cq),
        recv_depth_(opts.recv_depth) {
    std::lock_guard lock(fabric_->mu);
    id_ = fabric_->next_endpoint++;
    fabric_->endpoints[id_] = this;
  }
  ~LoopEndpoint() override {
    std::lock_guard lock(fabric_->mu);
    fabric_->endpoints.erase(id_);
    // Whoever connected to us sees us go, as a shm peer sees a socket hang up.
    for (auto& [id, ep] : fabric_->endpoints) {
      if (ep->peer_ != this) continue;
      ep->peer_ = nullptr;
      ep->report_lost_locked();
    }
  }

  std::vector<std::byte> address() const override {
    const LoopAddress a{kLoopMagic, rank_, static_cast<std::uint32_t>(::getpid()),
                        static_cast<std::uint32_t>(id_)};
    std::vector<std::byte> out(sizeof(a));
    std::memcpy(out.data(), &a, sizeof(a));
    return out;
  }

  void connect(std::span<const std::byte> peer_address) override {
    LoopAddress a{};
    if (peer_address.size() != sizeof(a))
      throw Error("loop connect to rank " + std::to_string(peer()) + ": address of " +
                  std::to_string(peer_address.size()) + " bytes, expected 16");
    std::memcpy(&a, peer_address.data(), sizeof(a));
    if (a.magic != kLoopMagic || a.rank != peer())
      throw Error("loop connect to rank " + std::to_string(peer()) +
                  ": not a loopback address of that rank (another transport or job?)");
    if (a.process != static_cast<std::uint32_t>(::getpid()))
      throw Error("loop connect to rank " + std::to_string(peer()) +
                  ": that rank is another process, and the loop transport joins threads of "
                  "one process only (it is the tests' fault injector): use shm between "
                  "processes on one host");
    std::lock_guard lock(fabric_->mu);
    const auto it = fabric_->endpoints.find(a.endpoint);
    if (it == fabric_->endpoints.end())
      throw Error("loop connect to rank " + std::to_string(peer()) +
                  ": its endpoint is gone (did that rank exit?)");
    peer_ = it->second;
  }

  Status post(std::span<const WorkRequest> requests) noexcept override {
    std::lock_guard lock(fabric_->mu);
    if (fabric_->dead.contains(rank_) || lost_) return Status::peer_lost;
    if (peer_ == nullptr) return Status::peer_lost;
    for (const WorkRequest& wr : requests)
      if (const Status st = post_one(wr); st != Status::ok) return st;
    return Status::ok;
  }

  Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                   std::size_t length) noexcept override {
    std::lock_guard lock(fabric_->mu);
    if (recvs_.size() >= recv_depth_) return Status::busy;
    if (length > 0 &&
        (buffer == nullptr || offset > buffer->size() || length > buffer->size() - offset))
      return Status::out_of_range;
    recvs_.push_back(Recv{wr_id, length > 0 ? buffer->data() + offset : nullptr, length});
    return Status::ok;
  }

  int rank() const noexcept { return rank_; }
  // The fabric's lock held: tell our owner the peer is gone (once).
  void report_lost_locked() {
    if (lost_) return;
    lost_ = true;
    Completion c;
    c.peer = peer();
    c.opcode = Opcode::error;
    c.status = Status::peer_lost;
    c.detail = EPIPE;
    c.detail_kind = DetailKind::errno_value;
    cq_.push(c);
  }

 private:
  struct Recv {
    std::uint64_t wr_id;
    std::byte* data;
    std::size_t length;
  };

  // The fabric's lock held.
  Status post_one(const WorkRequest& wr) {
    if (const Status st = check_bounds(wr); st != Status::ok) return st;
    LoopEndpoint& peer = *peer_;
    if (fabric_->dead.contains(peer.rank_)) return Status::peer_lost;
    const bool message = wr.op != WorkOp::write;
    const std::byte* src = wr.length > 0 ? wr.src->data() + wr.src_offset : nullptr;

    // Faults count messages only (what a protocol waits for).
    std::int64_t delay = 0;
    bool drop = false;
    const loopback::Fault* corrupt = nullptr;
    if (message) {
      const std::uint64_t index = fabric_->sent[{rank_, peer.rank_}]++;
      ++fabric_->stats.messages;
      for (const loopback::Fault& f : fabric_->faults) {
        if ((f.from >= 0 && f.from != rank_) || (f.to >= 0 && f.to != peer.rank_)) continue;
        if (index < f.nth || index - f.nth >= f.count) continue;
        switch (f.kind) {
          case loopback::FaultKind::kill_sender:
            ++fabric_->stats.killed;
            fabric_->kill_locked(rank_);
            return Status::peer_lost;
          case loopback::FaultKind::delay:
            delay = std::max(delay, f.delay_ns);
            break;
          case loopback::FaultKind::drop_completion:
            drop = true;
            break;
          case loopback::FaultKind::corrupt:
            corrupt = &f;
            break;
        }
      }
    }

    std::byte* landed = nullptr;
    std::uint64_t recv_id = 0;
    if (message) {
      if (peer.recvs_.empty()) return Status::no_receive;
      const Recv r = peer.recvs_.front();
      if (wr.op == WorkOp::send && wr.length > r.length) return Status::too_large;
      peer.recvs_.pop_front();
      recv_id = r.wr_id;
      if (wr.op == WorkOp::send) landed = r.data;
    }
    if (wr.op != WorkOp::send) {
      const auto it = fabric_->regions.find(wr.dst.rkey);
      if (it == fabric_->regions.end() || it->second.owner != peer.rank_) return Status::bad_key;
      const Region& reg = it->second;
      const std::uint64_t at = wr.dst.addr + wr.dst_offset;
      const auto base = reinterpret_cast<std::uint64_t>(reg.base);
      if (at < base || at - base > reg.length || wr.length > reg.length - (at - base))
        return Status::out_of_range;
      landed = reg.base + (at - base);
    }
    copy_in(landed, src, wr.length);
    if (corrupt != nullptr && corrupt->corrupt_offset < wr.length) {
      landed[corrupt->corrupt_offset] ^= std::byte{corrupt->corrupt_xor};
      ++fabric_->stats.corrupted;
    }

    if (message) {
      if (drop) {
        ++fabric_->stats.dropped;
      } else {
        Completion c;
        c.wr_id = recv_id;
        c.byte_len = static_cast<std::uint32_t>(wr.length);
        c.peer = rank_;
        c.opcode = wr.op == WorkOp::send ? Opcode::recv : Opcode::recv_rdma_with_imm;
        c.imm = wr.imm;
        c.has_imm = wr.op == WorkOp::write_with_imm;
        if (delay > 0) ++fabric_->stats.delayed;
        peer.cq_.push(c, delay > 0 ? now_ns() + delay : 0);
      }
    }
    if (wr.signaled) {
      Completion c;
      c.wr_id = wr.wr_id;
      c.peer = peer.rank_;
      c.opcode = wr.op == WorkOp::write  ? Opcode::write
                 : wr.op == WorkOp::send ? Opcode::send
                                         : Opcode::write_with_imm;
      cq_.push(c);
    }
    return Status::ok;
  }

  friend struct Fabric;
  std::shared_ptr<Fabric> fabric_;
  int rank_;
  LoopCompletionQueue& cq_;
  std::size_t recv_depth_;
  std::uint64_t id_ = 0;
  // Guarded by the fabric's lock.
  LoopEndpoint* peer_ = nullptr;
  bool lost_ = false;
  std::deque<Recv> recvs_;
};

void Fabric::kill_locked(int rank) {
  if (!dead.insert(rank).second) return;
  for (auto& [id, ep] : endpoints)
    if (ep->peer() == rank && ep->rank() != rank) ep->report_lost_locked();
}

class LoopDevice final : public Device {
 public:
  explicit LoopDevice(DeviceOptions opts)
      : Device(std::move(opts)), fabric_(fabric_of(options().job_key)) {}
  Transport transport() const noexcept override { return Transport::loopback; }
  std::string name() const override { return "loop"; }
  std::string describe() const override {
    return "loop (in-process fabric, job '" + options().job_key + "', rank " +
           std::to_string(rank()) + ")";
  }
  DeviceLimits limits() const noexcept override { return DeviceLimits{std::size_t{1} << 30, 0, 0}; }
  std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) override {
    const std::size_t len = (std::max<std::size_t>(bytes, 1) + kPage - 1) / kPage * kPage;
    void* p = std::aligned_alloc(kPage, len);
    if (p == nullptr)
      throw Error("loop allocate: " + std::to_string(bytes) + " bytes: out of memory");
    std::memset(p, 0, len);
    return std::make_unique<LoopMemoryRegion>(fabric_, static_cast<std::byte*>(p), bytes, rank());
  }
  std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) override {
    if (data == nullptr && bytes > 0) throw Error("loop register_memory: null buffer");
    return std::make_unique<LoopMemoryRegion>(data, bytes);
  }
  std::unique_ptr<CompletionQueue> create_completion_queue(int /*depth*/) override {
    return std::make_unique<LoopCompletionQueue>();
  }
  std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                            const EndpointOptions& opts) override {
    auto* lcq = dynamic_cast<LoopCompletionQueue*>(&cq);
    if (lcq == nullptr) throw Error("loop create_endpoint: the completion queue is not a loop one");
    return std::make_unique<LoopEndpoint>(fabric_, rank(), *lcq, peer, opts);
  }

 private:
  std::shared_ptr<Fabric> fabric_;
};

std::unique_ptr<Device> open_loopback_device(const DeviceOptions& options) {
  return std::make_unique<LoopDevice>(options);
}

// Device::open("loop") works in every program linked with this library
// (whole: tests/loopback/CMakeLists.txt), from before main.
const bool registered = [] {
  set_loopback_factory(&open_loopback_device);
  return true;
}();

}  // namespace

}  // namespace tw::verbs::detail

namespace tw::verbs::loopback {

void inject(std::string_view job_key, const Fault& fault) {
  auto f = detail::fabric_of(job_key);
  std::lock_guard lock(f->mu);
  f->faults.push_back(fault);
}

void kill(std::string_view job_key, int rank) {
  auto f = detail::fabric_of(job_key);
  std::lock_guard lock(f->mu);
  ++f->stats.killed;
  f->kill_locked(rank);
}

FaultStats stats(std::string_view job_key) {
  auto f = detail::fabric_of(job_key);
  std::lock_guard lock(f->mu);
  return f->stats;
}

void reset(std::string_view job_key) {
  detail::Registry& reg = detail::registry();
  std::lock_guard lock(reg.mu);
  if (const auto it = reg.fabrics.find(job_key); it != reg.fabrics.end()) reg.fabrics.erase(it);
}

}  // namespace tw::verbs::loopback
