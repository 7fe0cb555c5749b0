// AheadThread: the thread a Pipeline runs a declared frame's exchange and
// route solve on while the renderer renders (Pipeline::declare). One job at
// a time; the thread sleeps on a condition variable between jobs, so it
// costs no CPU while the renderer has the cores. Internal to the pipeline
// layer.
#pragma once

#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace tw::pipeline {

class AheadThread {
 public:
  // `work` runs once per start(), on the thread (set once: starting a frame
  // allocates nothing).
  explicit AheadThread(std::function<void()> work);
  ~AheadThread();  // waits for a running job (it ends by its own deadline)
  AheadThread(const AheadThread&) = delete;
  AheadThread& operator=(const AheadThread&) = delete;

  // Starts the work on the thread; the previous run must have been finished().
  void start();
  // Blocks until the job has run; rethrows what it threw.
  void finish();

 private:
  void loop();

  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::function<void()> work_;
  bool pending_ = false;  // started, not yet picked up by the thread
  bool running_ = false;  // started and not yet finished()
  bool ran_ = false;      // the job has returned (or thrown)
  bool stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;  // last: starts once the state above exists
};

}  // namespace tw::pipeline
