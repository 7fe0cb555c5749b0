// Mesh: create, exchange addresses, connect.
#include "tilewire/verbs/mesh.hpp"

#include <algorithm>
#include <string>

#include "tilewire/verbs/status.hpp"

namespace tw::verbs {

std::vector<int> Mesh::all_peers(const Bootstrap& boot) {
  std::vector<int> p;
  for (int r = 0; r < boot.size(); ++r) {
    if (r != boot.rank()) p.push_back(r);
  }
  return p;
}

Mesh::Mesh(Device& device, CompletionQueue& cq, Bootstrap& boot, std::vector<int> peers,
           const EndpointOptions& options)
    : peers_(std::move(peers)), by_rank_(static_cast<std::size_t>(boot.size()), nullptr) {
  std::sort(peers_.begin(), peers_.end());
  std::vector<Blob> out(static_cast<std::size_t>(boot.size()));
  for (int p : peers_) {
    if (p < 0 || p >= boot.size()) {
      throw Error("Mesh: peer rank " + std::to_string(p) + " is outside 0.." +
                  std::to_string(boot.size() - 1));
    }
    endpoints_.push_back(device.create_endpoint(cq, p, options));
    by_rank_[static_cast<std::size_t>(p)] = endpoints_.back().get();
    out[static_cast<std::size_t>(p)] = endpoints_.back()->address();
  }
  const std::vector<Blob> in = boot.alltoall(out);
  for (int p : peers_) {
    const Blob& addr = in[static_cast<std::size_t>(p)];
    if (addr.empty()) {
      throw Error("Mesh: rank " + std::to_string(boot.rank()) + " lists rank " + std::to_string(p) +
                  " as a peer, but rank " + std::to_string(p) + " does not list it back");
    }
    by_rank_[static_cast<std::size_t>(p)]->connect(addr);
  }
}

Endpoint& Mesh::to(int peer) const {
  if (!has(peer)) throw Error("Mesh: no endpoint to rank " + std::to_string(peer));
  return *by_rank_[static_cast<std::size_t>(peer)];
}

}  // namespace tw::verbs
