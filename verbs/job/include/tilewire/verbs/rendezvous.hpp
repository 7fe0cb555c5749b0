// Rendezvous: setup blobs between two ranks without the rest of the job, what
// connections on demand are made through (docs/ARCHITECTURE.md, "Connections
// on demand"). Every rank listens on a TCP port of its own, served by a
// thread of its own, so a post never waits for the receiving rank to be
// anywhere in particular; the listeners' addresses (8 bytes a rank) are
// gathered once, through the bootstrap, when the Rendezvous is made.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/unique_fd.hpp"
#include "tilewire/verbs/bootstrap.hpp"

namespace tw::verbs {

class Rendezvous {
 public:
  // Collective over all ranks of `boot` (one all-gather).
  explicit Rendezvous(Bootstrap& boot);
  ~Rendezvous();
  Rendezvous(const Rendezvous&) = delete;
  Rendezvous& operator=(const Rendezvous&) = delete;

  // Hands `blob` to rank `peer` under `tag` and returns once its listener
  // has stored it. Throws tw::Error naming the peer when it cannot be
  // reached before the deadline or refuses (another job's key).
  void post(int peer, std::uint64_t tag, std::span<const std::byte> blob, Deadline deadline);
  // The blob rank `peer` posted us under `tag`, once it is here. Throws
  // tw::Error naming the peer at the deadline, or "peer lost" as soon as
  // the job's liveness knows it gone.
  Blob take(int peer, std::uint64_t tag, Deadline deadline);
  // Tells rank `peer`, waiting in take(tag), that this rank gave up: its
  // take() throws naming this rank and `why`. Best effort (never throws).
  void post_failure(int peer, std::uint64_t tag, const std::string& why,
                    Deadline deadline) noexcept;

  // Blobs refused by the listener (wrong magic, another job, malformed).
  std::uint64_t refused() const;
  // Rank `rank`'s listener as "a.b.c.d:port" (messages, tests).
  std::string address(int rank) const;

 private:
  struct Address {
    std::uint32_t ipv4 = 0;  // network order
    std::uint16_t port = 0;  // network order
  };
  void serve() noexcept;
  bool serve_one(int conn) noexcept;
  void send(int peer, std::uint32_t magic, std::uint64_t tag, std::span<const std::byte> blob,
            Deadline deadline);

  const Bootstrap& boot_;
  std::uint64_t job_hash_ = 0;
  UniqueFd listen_;
  UniqueFd wake_;              // eventfd: the destructor stops the thread
  std::vector<Address> book_;  // by rank
  mutable std::mutex mu_;
  std::condition_variable arrived_;
  struct Posted {
    Blob blob;
    bool failure = false;  // blob holds the poster's reason
  };
  std::map<std::pair<int, std::uint64_t>, Posted> inbox_;  // (from rank, tag)
  std::uint64_t refused_ = 0;
  std::thread thread_;
};

}  // namespace tw::verbs
