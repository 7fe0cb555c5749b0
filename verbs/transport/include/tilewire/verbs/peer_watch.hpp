// PeerWatch: what the transport asks of the job about a peer, so that a
// connect waiting for a rank that has died ends at once instead of at its
// deadline. The job's Bootstrap answers from its liveness connections
// (tilewire/verbs/bootstrap.hpp); the transport only reads, and knows
// nothing of how the job learns.
#pragma once

#include <chrono>
#include <string>

namespace tw::verbs {

// How long a wait sleeps before it looks at the watch again: a rank
// waiting for a dead one names it within about this (plus the moment the
// job's root takes to tell it).
inline constexpr std::chrono::milliseconds kLivenessSlice{100};

class PeerWatch {
 public:
  virtual ~PeerWatch() = default;
  // Whether `rank`'s process is known to have ended without leaving.
  virtual bool is_lost(int rank) const noexcept = 0;
  // What was seen of `rank`'s loss ("" while it is not known lost).
  virtual std::string lost_reason(int rank) const = 0;
};

}  // namespace tw::verbs
