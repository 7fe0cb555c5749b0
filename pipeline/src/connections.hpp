// Connections: the stage engine's links to its peers, made the first frame a
// route needs a peer and closed once the pair has been idle for a while
// (docs/ARCHITECTURE.md, "Connections on demand"). Internal to the layer.
//
// Both ends of a pair see the same routes, so they need each other in the
// same frames: they connect in the same frame (through the Rendezvous, not
// the whole job) and agree without a message on when the pair has been idle
// long enough to close, and then close it together (ChannelHub::close). What
// a rank holds therefore follows its routes, not the size of the job.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/receive_pool.hpp"
#include "tilewire/verbs/rendezvous.hpp"

namespace tw::pipeline {

// A packet of a stage that waits in its tile buffer for credit.
struct PendingPacket {
  std::int32_t stage = 0;
  std::int32_t packet = 0;
};

// One peer: an endpoint and a channel each way; what the peer sends lands
// in the rank's receive pool.
struct Link {
  Link(verbs::Device& d, std::unique_ptr<verbs::Endpoint> e, const verbs::ChannelConfig& c,
       verbs::ReceivePool& pool)
      : endpoint(std::move(e)), tx(d, *endpoint, c), rx(d, *endpoint, c, pool) {}
  std::unique_ptr<verbs::Endpoint> endpoint;  // first: outlives the channels on it
  verbs::ChannelSender tx;
  verbs::ChannelReceiver rx;
  std::vector<PendingPacket> pending;  // waiting for credit, oldest first from `head`
  std::size_t head = 0;
  std::uint32_t last_used = 0;  // the last frame whose routes named this peer
  bool grant_checked = false;   // this frame's grant from the peer matched our sends
  bool backlog() const noexcept { return head < pending.size(); }
};

struct ConnectionLimits {
  // Links a rank may hold at once (its completion queue is sized by it).
  // TW_MAX_PEERS.
  int max_peers = static_cast<int>(core::knob_default("TW_MAX_PEERS"));
  // A pair no route has needed for this many frames is closed. TW_IDLE_FRAMES.
  std::uint32_t idle_frames = static_cast<std::uint32_t>(core::knob_default("TW_IDLE_FRAMES"));
  // The most a rank's receive pool holds (never fewer slots than
  // max_peers), and the staging copies its links aim to hold. A frame
  // grants each peer that sends to it the slots it sends, up to the
  // channel's; when they do not fit, the largest grants are halved. A link
  // made while the rank holds many gets the most staging slots (up to the
  // channel's, at least 4) that keep all its links within this: what keeps
  // a link busy is the link's bandwidth-delay product, a few slots, and the
  // rank's ingress is shared by all of them. Fewer slots mean more credit
  // round trips: at 63 links of 8 slots instead of 16 a frame took 14%
  // longer on an oversubscribed host (docs/PERFORMANCE.md), so the default
  // leaves up to 128 links of 64 KiB packets whole. TW_RING_BUDGET.
  std::uint64_t ring_budget_bytes = core::knob_default("TW_RING_BUDGET");
  static ConnectionLimits from_environment();
  // Staging slots of a link made while the rank holds `links` links in all.
  std::uint32_t slots_for(std::size_t links, const verbs::ChannelConfig& channel) const noexcept;
};

// The packets one peer and this rank exchange one way in a frame (what it
// sends this rank, or what this rank sends it).
struct PeerPackets {
  std::int32_t peer = 0;
  std::uint32_t messages = 0;
};

class Connections {
 public:
  // Collective (the Rendezvous's one all-gather); connects nothing yet.
  Connections(verbs::Device& device, verbs::Bootstrap& boot, const verbs::ChannelConfig& channel,
              const verbs::EndpointOptions& endpoint, const ConnectionLimits& limits);
  ~Connections();

  // Frame `frame` needs `peers` (ascending, without this rank): connects
  // those not connected and closes the pairs idle for more than
  // idle_frames. Every rank calls it once per frame, with frames counting
  // up. Throws tw::Error naming the peer (a rendezvous or handshake that
  // fails or passes the deadline) or the limit.
  void prepare(std::span<const std::int32_t> peers, std::uint32_t frame, Deadline deadline);
  // Then, once this rank's previous frame has ended (everything it received
  // consumed): frame `frame` starts on every link, each peer in `inbound`
  // (connected, ascending) is granted a run of the receive pool for its
  // messages (verbs/receive_pool.hpp), and every other connected peer a
  // grant of none, so that a peer that means to send here anyway learns
  // the two disagree instead of waiting; every grant carries `tag`.
  // Throws tw::Error naming the peer.
  void grant(std::span<const PeerPackets> inbound, std::uint32_t frame, std::uint32_t tag);

  // The link to `peer` (null: not connected).
  Link* find(int peer) const noexcept {
    return peer >= 0 && static_cast<std::size_t>(peer) < by_rank_.size()
               ? by_rank_[static_cast<std::size_t>(peer)]
               : nullptr;
  }
  const std::vector<int>& peers() const noexcept { return peers_; }  // connected, ascending
  verbs::ChannelHub& hub() noexcept { return *hub_; }

  std::size_t registered_bytes() const noexcept;  // the pool, every link's staging and words
  std::size_t receive_bytes() const noexcept;     // the pool and the links' receive words
  std::uint64_t granted_bytes() const noexcept { return granted_bytes_; }  // the last frame's
  std::uint64_t connects() const noexcept { return connects_; }            // pairs made so far
  std::uint64_t closes() const noexcept { return closes_; }                // pairs closed so far

 private:
  void connect(std::span<const int> fresh, std::uint32_t frame, Deadline deadline);
  void close(std::span<const int> idle, Deadline deadline);
  void wait(Deadline deadline, int peer, const char* what);

  verbs::Device& device_;
  verbs::Bootstrap& boot_;
  verbs::ChannelConfig channel_;
  verbs::EndpointOptions endpoint_;
  ConnectionLimits limits_;
  std::unique_ptr<verbs::CompletionQueue> cq_;
  std::unique_ptr<verbs::ChannelHub> hub_;
  std::unique_ptr<verbs::Rendezvous> rendezvous_;
  std::unique_ptr<verbs::ReceivePool> pool_;  // before links_: outlives their receivers
  std::vector<std::unique_ptr<Link>> links_;  // connected, in peers_ order
  std::vector<int> peers_;
  std::vector<Link*> by_rank_;         // 8 bytes a rank: the only per-rank state here
  std::vector<int> fresh_, idle_;      // prepare()'s scratch
  std::vector<std::uint32_t> wishes_;  // grant()'s scratch
  std::uint64_t connects_ = 0, closes_ = 0;
  std::uint64_t granted_bytes_ = 0;
  // The most slots a frame granted since the pool last fitted, and how many
  // frames that covers: a pool larger than twice a window's peak shrinks.
  std::uint32_t peak_slots_ = 0, peak_frames_ = 0;
};

}  // namespace tw::pipeline
