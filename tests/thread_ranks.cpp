// run_threads: ranks as threads over the loopback fabric.
#include "thread_ranks.hpp"

#include <condition_variable>
#include <exception>
#include <mutex>
#include <random>
#include <thread>

#include "multiprocess.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/testing/loopback.hpp"

namespace tw::testing {

std::string fresh_job_key() {
  static std::mutex mu;
  static std::uint64_t n = 0;
  std::lock_guard lock(mu);
  std::random_device rd;
  return "loop-test-" + std::to_string(rd()) + "-" + std::to_string(++n);
}

std::vector<ThreadResult> run_threads(
    int n, const std::string& job_key,
    const std::function<void(const verbs::BootstrapConfig&)>& body, std::chrono::seconds timeout) {
  const int port = free_port();
  std::vector<ThreadResult> results(static_cast<std::size_t>(n));
  std::mutex mu;
  std::condition_variable cv;
  int running = n;
  std::vector<std::thread> threads;
  for (int r = 0; r < n; ++r) {
    threads.emplace_back([&, r] {
      const verbs::BootstrapConfig c = job_config(r, n, port, job_key, std::chrono::seconds(10));
      ThreadResult& res = results[static_cast<std::size_t>(r)];
      res.rank = r;
      try {
        body(c);
      } catch (const std::exception& e) {
        res.error = e.what();
        if (res.error.empty()) res.error = "(exception without a message)";
      }
      std::lock_guard lock(mu);
      --running;
      cv.notify_all();
    });
  }
  {
    std::unique_lock lock(mu);
    if (!cv.wait_for(lock, timeout, [&] { return running == 0; })) {
      ADD_FAILURE() << "in-process job did not finish within " << timeout.count()
                    << " s; killing every rank on its fabric";
      for (int r = 0; r < n; ++r)
        verbs::loopback::kill(job_key, r);
    }
  }
  for (std::thread& t : threads)
    t.join();
  return results;
}

}  // namespace tw::testing
