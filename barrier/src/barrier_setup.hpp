// Setup steps the tree and the dissemination barrier share: receives kept
// posted per neighbour, every rank's address of a table, and the wait
// slice after which a wait looks at the job's liveness.
#pragma once

#include <string>
#include <vector>

#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/memory_region.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::barrier::detail {

// A wait sleeps until the deadline or one liveness slice, whichever is
// first, so a rank lost without an RDMA error is named within the slice
// (Bootstrap::lost_rank) instead of at the deadline.
inline Deadline liveness_slice(Deadline deadline) noexcept {
  const Deadline slice = Deadline::after(verbs::kLivenessSlice);
  return slice.at_ns() < deadline.at_ns() ? slice : deadline;
}

// Receives kept posted per neighbour: one message per epoch and direction
// is in flight at most, plus an abort; 8 leaves room.
inline constexpr int kRecvsPerPeer = 8;

inline void post_receives(verbs::Mesh& mesh, int per_peer = kRecvsPerPeer) {
  for (int p : mesh.peers()) {
    for (int i = 0; i < per_peer; ++i) {
      if (mesh.to(p).post_recv(0, nullptr, 0, 0) != verbs::Status::ok) {
        throw Error("barrier: cannot post receives for rank " + std::to_string(p));
      }
    }
  }
}

// Collective: the RemoteBuffer of every rank's `mr`, by rank.
inline std::vector<verbs::RemoteBuffer> all_remote(verbs::Bootstrap& boot,
                                                   const verbs::MemoryRegion& mr) {
  const auto mine = mr.remote().to_bytes();
  std::vector<verbs::RemoteBuffer> out;
  for (const auto& b : boot.allgather(mine))
    out.push_back(verbs::RemoteBuffer::from_bytes(b));
  return out;
}

}  // namespace tw::barrier::detail
