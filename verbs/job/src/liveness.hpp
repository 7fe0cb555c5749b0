// Liveness: learns within milliseconds that a rank of the job has died,
// whatever the RDMA device says (rxe reports nothing when a peer's process
// is killed; an RC queue pair only times out). Beside the bootstrap's own
// connections, every rank keeps one more TCP connection to the root, used
// for nothing else: the kernel closes it when the process ends, however it
// ends. The root sees the close, and tells every other rank which rank was
// lost; a rank that sees the root's connection close has lost the root. A
// rank that leaves cleanly says so first, and is not lost.
//
// Cost: one connection per rank (N - 1 at the root, as the bootstrap
// already holds), a thread per rank asleep in poll(), one frame at startup;
// nothing on the data path. The consumers (bootstrap waits, the barriers,
// the stage engine) read lost() once per wait slice.
#pragma once

#include <sys/socket.h>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/unique_fd.hpp"

namespace tw::verbs {

class Liveness {
 public:
  // The root: `listener` is bound and listening; accepts size - 1 ranks,
  // each of which sends its rank and `job_hash`, by the deadline.
  static std::unique_ptr<Liveness> accept(UniqueFd listener, int size, std::uint64_t job_hash,
                                          Deadline d);
  // Any other rank: connects to the root's liveness listener.
  static std::unique_ptr<Liveness> join(const sockaddr_storage& root, socklen_t root_len, int rank,
                                        std::uint64_t job_hash, Deadline d);
  // Says goodbye (so this rank is not reported lost) and stops the watcher.
  ~Liveness();
  Liveness(const Liveness&) = delete;
  Liveness& operator=(const Liveness&) = delete;

  // The first rank known lost, or -1; and what was seen.
  int lost() const noexcept { return lost_.load(std::memory_order_acquire); }
  // The same, waiting until a loss is known or the deadline passes.
  int await_lost(Deadline d) const;
  std::string reason() const;
  // Every rank known lost is known, not only the first: a wait on a second
  // dead peer ends when its loss is heard, not at its deadline.
  bool is_lost(int rank) const noexcept;
  std::string reason_of(int rank) const;  // "" while `rank` is not known lost

 private:
  Liveness(int rank, std::vector<UniqueFd> peers);
  void watch();  // the watcher thread
  void mark_lost(int rank, const std::string& why);
  const std::string* why_lost_locked(int rank) const noexcept;  // mu_ held; null: not lost
  int rank_;
  std::vector<UniqueFd> peers_;  // root: by rank (index 0 empty); others: [0] = root
  std::vector<bool> left_;       // a peer said goodbye
  UniqueFd wake_;                // eventfd: the destructor stops the watcher
  std::atomic<int> lost_{-1};    // the first rank lost (set once lost_ranks_ has it)
  mutable std::mutex mu_;
  mutable std::condition_variable known_;  // lost_ set
  // Ranks lost and what was seen, in the order heard: as many as died
  // (not one per rank of the job), read only on a wait's slow path.
  std::vector<std::pair<int, std::string>> lost_ranks_;
  std::thread watcher_;
};

}  // namespace tw::verbs
