// WorkerPool: the threads a rank composites on. The progress loop stays one
// thread; when it composites a packet it hands the packet's rows to the
// pool and works on the first share itself (fork-join), so the channels,
// credits and ordering stay as they are. Workers spin briefly between jobs
// (a packet follows a packet), then sleep on a futex, so an idle rank costs
// no CPU. Internal to the pipeline layer.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace tw::pipeline {

class WorkerPool {
 public:
  // `threads` in all, the caller's included: threads - 1 workers start.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int size() const noexcept { return static_cast<int>(workers_.size()) + 1; }

  // Runs body(worker, begin, end) over [0, n) in size() contiguous shares,
  // share 0 on the calling thread; returns when every share is done. Hot
  // path: allocates nothing; `body` must not throw.
  template <typename F>
  void run(int n, const F& body) noexcept {
    if (n <= 0) return;
    if (workers_.empty() || n == 1) return body(0, 0, n);
    run_erased(n, &body,
               [](const void* c, int w, int b, int e) { (*static_cast<const F*>(c))(w, b, e); });
  }

 private:
  using Call = void (*)(const void*, int, int, int);
  void run_erased(int n, const void* ctx, Call call) noexcept;
  void share(int worker) noexcept;  // runs worker's share of the current job
  void worker_main(int worker) noexcept;

  std::vector<std::thread> workers_;
  // The current job, published by the epoch's release increment.
  const void* ctx_ = nullptr;
  Call call_ = nullptr;
  int n_ = 0;
  std::atomic<std::uint64_t> epoch_{0};
  std::atomic<int> pending_{0};  // workers still on the current job
  std::atomic<bool> stop_{false};
};

// Threads a rank composites on: TW_THREADS when set; else the CPUs of this
// process's affinity mask, shared among the ranks the launcher says run on
// this host (1 when it does not say, or when they outnumber the CPUs).
int default_threads();

}  // namespace tw::pipeline
