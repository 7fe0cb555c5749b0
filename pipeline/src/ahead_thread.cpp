// AheadThread (see ahead_thread.hpp).
#include "ahead_thread.hpp"

#include <utility>

namespace tw::pipeline {

AheadThread::AheadThread(std::function<void()> work)
    : work_(std::move(work)), thread_([this] { loop(); }) {}

AheadThread::~AheadThread() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

void AheadThread::start() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = true;
    running_ = true;
    ran_ = false;
    error_ = nullptr;
  }
  wake_.notify_one();
}

void AheadThread::finish() {
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return ran_ || !running_; });
  running_ = false;
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

void AheadThread::loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || pending_; });
    if (pending_) {  // work started before a stop still runs: its caller waits for it
      pending_ = false;
      lock.unlock();
      std::exception_ptr error;
      try {
        work_();
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      error_ = error;
      ran_ = true;
      done_.notify_all();
    }
    if (stop_) return;
  }
}

}  // namespace tw::pipeline
