// WorkerPool and the default thread count (see worker_pool.hpp).
#include "worker_pool.hpp"

#include <immintrin.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <mutex>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/host.hpp"

namespace tw::pipeline {

namespace {
// How long a worker, or the caller waiting for its workers, polls before it
// sleeps: about one packet's compositing.
constexpr std::int64_t kSpinNs = 50'000;
}  // namespace

WorkerPool::WorkerPool(int threads) {
  for (int w = 1; w < threads; ++w)
    workers_.emplace_back([this, w] { worker_main(w); });
}

WorkerPool::~WorkerPool() {
  stop_.store(true, std::memory_order_relaxed);
  epoch_.fetch_add(1, std::memory_order_release);
  epoch_.notify_all();
  for (std::thread& t : workers_)
    t.join();
}

void WorkerPool::share(int worker) noexcept {
  const int parts = size();
  const int begin = static_cast<int>(static_cast<std::int64_t>(n_) * worker / parts);
  const int end = static_cast<int>(static_cast<std::int64_t>(n_) * (worker + 1) / parts);
  if (begin < end) call_(ctx_, worker, begin, end);
}

void WorkerPool::run_erased(int n, const void* ctx, Call call) noexcept {
  ctx_ = ctx;
  call_ = call;
  n_ = n;
  pending_.store(static_cast<int>(workers_.size()), std::memory_order_relaxed);
  epoch_.fetch_add(1, std::memory_order_release);
  epoch_.notify_all();
  share(0);
  const std::int64_t until = now_ns() + kSpinNs;
  for (int left = pending_.load(std::memory_order_acquire); left != 0;
       left = pending_.load(std::memory_order_acquire)) {
    if (now_ns() < until)
      _mm_pause();
    else
      pending_.wait(left, std::memory_order_acquire);
  }
}

void WorkerPool::worker_main(int worker) noexcept {
  std::uint64_t seen = 0;
  for (;;) {
    const std::int64_t until = now_ns() + kSpinNs;
    std::uint64_t e = epoch_.load(std::memory_order_acquire);
    while (e == seen) {
      if (now_ns() < until) {
        _mm_pause();
      } else {
        epoch_.wait(seen, std::memory_order_acquire);
      }
      e = epoch_.load(std::memory_order_acquire);
    }
    seen = e;
    if (stop_.load(std::memory_order_relaxed)) return;
    share(worker);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_one();
  }
}

int default_threads() {
  cpu_set_t set;
  CPU_ZERO(&set);
  const int mine = sched_getaffinity(0, sizeof(set), &set) == 0 ? CPU_COUNT(&set) : 1;
  if (const auto t = core::knob_count("TW_THREADS")) {
    // Asked for, so given; but threads that outnumber the CPUs wait for each
    // other's time slices (256 on 2 CPUs ran 3000 times slower): say so once.
    static std::once_flag warned;
    if (static_cast<int>(*t) > mine)
      std::call_once(warned, [&] {
        std::fprintf(stderr,
                     "tilewire: TW_THREADS=%llu is more than the %d CPUs this rank may run on: "
                     "its threads will wait for each other\n",
                     static_cast<unsigned long long>(*t), mine);
      });
    return static_cast<int>(*t);
  }
  const int local = verbs::local_ranks();
  if (local <= 0 || verbs::oversubscribed()) return 1;
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  const int share = std::max(1, static_cast<int>(online > 0 ? online : 1) / local);
  return std::clamp(std::min(mine, share), 1, 256);
}

}  // namespace tw::pipeline
