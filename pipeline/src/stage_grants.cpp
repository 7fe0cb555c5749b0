// Stage engine: the frame's grants. Which peers send this rank how many
// packets (its receive pool's grants to them), how many it sends each, and
// each peer's grant checked against the latter (stage_engine.hpp).
#include <algorithm>
#include <string>

#include "stage_engine.hpp"

namespace tw::pipeline {

namespace {

// One entry a peer, ascending, its messages summed.
void merge_by_peer(std::vector<PeerPackets>& v) {
  std::sort(v.begin(), v.end(),
            [](const PeerPackets& a, const PeerPackets& b) { return a.peer < b.peer; });
  std::size_t n = 0;
  for (const PeerPackets& in : v) {
    if (n > 0 && v[n - 1].peer == in.peer) {
      v[n - 1].messages += in.messages;
    } else {
      v[n++] = in;
    }
  }
  v.resize(n);
}

}  // namespace

void StageEngine::grant_receives(const LocalRoutes& routes, std::uint32_t frame,
                                 std::uint32_t layout_checksum) {
  const int me = boot_.rank();
  inbound_.clear();
  outbound_.clear();
  for (const StagePlan& s : plan_.stages) {
    if (s.route.upstream >= 0 && s.route.upstream != me)
      inbound_.push_back({s.route.upstream, static_cast<std::uint32_t>(s.packets)});
    for (std::uint32_t k = 0; k < s.dest_count; ++k)
      if (const std::int32_t d = plan_.dests[s.dest_begin + k]; d != me)
        outbound_.push_back({d, static_cast<std::uint32_t>(s.packets)});
  }
  for (std::size_t i = 0; i < routes.display_tiles.size(); ++i) {
    const DisplayTile& d = routes.display_tiles[i];
    if (d.tail >= 0 && d.tail != me) inbound_.push_back({d.tail, plan_.display_packets[i]});
  }
  merge_by_peer(inbound_);
  merge_by_peer(outbound_);
  try {
    conns_->grant(inbound_, frame, layout_checksum);
  } catch (const Error& e) {
    throw Error("pipeline frame " + std::to_string(frame) + " on rank " + std::to_string(me) +
                ": " + e.what());
  }
  for (const int p : conns_->peers())
    conns_->find(p)->grant_checked = false;
  unchecked_ = conns_->peers().size();
}

std::uint32_t StageEngine::packets_to(int peer) const noexcept {
  const auto it = std::lower_bound(outbound_.begin(), outbound_.end(), peer,
                                   [](const PeerPackets& a, int p) { return a.peer < p; });
  return it != outbound_.end() && it->peer == peer ? it->messages : 0;
}

bool StageEngine::check_grants(const FrameWork& w) {
  const std::size_t before = unchecked_;
  for (const int p : conns_->peers()) {
    Link& l = *conns_->find(p);
    if (l.grant_checked) continue;
    if (l.tx.refused_grant())
      fail(w, "a grant whose first sequence number is not this rank's next message", p);
    if (!l.tx.granted()) continue;
    l.grant_checked = true;
    --unchecked_;
    if (l.tx.grant_tag() != w.layout_checksum)
      fail(w,
           "a grant for another layout (checksum " + std::to_string(l.tx.grant_tag()) +
               ", this rank's " + std::to_string(w.layout_checksum) +
               "): the ranks' predicted layouts disagree",
           p);
    if (const std::uint32_t mine = packets_to(p); l.tx.granted_messages() != mine)
      fail(w,
           "the peer expects " + std::to_string(l.tx.granted_messages()) +
               " packets from this rank, whose routes send it " + std::to_string(mine),
           p);
  }
  return unchecked_ != before;
}

}  // namespace tw::pipeline
