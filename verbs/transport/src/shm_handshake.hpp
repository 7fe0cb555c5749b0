// The shm backend's connection handshake: the address an endpoint publishes,
// the hello two endpoints trade over an abstract Unix socket (with the arena
// and eventfd descriptors as SCM_RIGHTS), and the socket helpers.
#pragma once

#include <sys/socket.h>
#include <sys/un.h>

#include <cstdint>
#include <string>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/unique_fd.hpp"

namespace tw::verbs::detail {

inline constexpr std::uint32_t kHelloMagic = 0x54574845;  // "TWHE"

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

// The abstract-namespace address of a socket name (no file system entry).
sockaddr_un abstract_addr(const std::string& name, socklen_t& len);
// Sends one hello with up to two descriptors (fd_a < 0: none).
void send_hello(int sock, const ShmHello& h, int fd_a, int fd_b, int peer);
// Receives one hello with up to two descriptors; false when `deadline` passes.
bool recv_hello(int sock, ShmHello& h, UniqueFd fds[2], Deadline deadline, int peer);

}  // namespace tw::verbs::detail
