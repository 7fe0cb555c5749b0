// Mesh: connected endpoints from this rank to a set of peers, set up through
// the bootstrap in one collective step.
#pragma once

#include <memory>
#include <vector>

#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::verbs {

class Mesh {
 public:
  // Collective over all ranks of `boot`. `peers` lists the ranks this rank
  // connects to; the relation must be symmetric (j in peers of i iff i in
  // peers of j). An empty list with all_peers = true means every other rank.
  Mesh(Device& device, CompletionQueue& cq, Bootstrap& boot, std::vector<int> peers,
       const EndpointOptions& options = {});
  static std::vector<int> all_peers(const Bootstrap& boot);

  Endpoint& to(int peer) const;  // throws tw::Error when peer is not connected
  bool has(int peer) const noexcept {
    return peer >= 0 && peer < static_cast<int>(by_rank_.size()) &&
           by_rank_[static_cast<std::size_t>(peer)] != nullptr;
  }
  const std::vector<int>& peers() const noexcept { return peers_; }

 private:
  std::vector<int> peers_;
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
  std::vector<Endpoint*> by_rank_;
};

}  // namespace tw::verbs
