// Connections: connect on a route's first need, close together when idle.
#include "connections.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <string>

#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::pipeline {
namespace {

// How long telling a peer of a failed connection may take (it may be gone).
constexpr std::chrono::milliseconds kTellTimeout{500};

// Rendezvous tags: a pair connects at most once a frame, in two steps
// (endpoint addresses, then the channels' memory keys).
std::uint64_t tag_of(std::uint32_t frame, std::uint32_t step) {
  return (std::uint64_t{frame} << 1) | step;
}

verbs::Blob channel_blob(const Link& l) {
  const verbs::Blob ring = l.rx.blob(), credit = l.tx.blob();
  verbs::Blob out(sizeof(std::uint32_t) + ring.size() + credit.size());
  const auto n = static_cast<std::uint32_t>(ring.size());
  std::memcpy(out.data(), &n, sizeof(n));
  std::memcpy(out.data() + sizeof(n), ring.data(), ring.size());
  std::memcpy(out.data() + sizeof(n) + ring.size(), credit.data(), credit.size());
  return out;
}

}  // namespace

ConnectionLimits ConnectionLimits::from_environment() {
  ConnectionLimits l;
  l.max_peers = static_cast<int>(std::max<std::uint64_t>(
      1, core::knob_count_or("TW_MAX_PEERS", static_cast<std::uint64_t>(l.max_peers))));
  l.idle_frames = static_cast<std::uint32_t>(core::knob_count_or("TW_IDLE_FRAMES", l.idle_frames));
  l.ring_budget_bytes = core::knob_count_or("TW_RING_BUDGET", l.ring_budget_bytes);
  return l;
}

std::uint32_t ConnectionLimits::slots_for(std::size_t links,
                                          const verbs::ChannelConfig& channel) const noexcept {
  const std::uint32_t least = std::min(4U, channel.slots);
  const std::uint64_t per_link =
      ring_budget_bytes / (std::max<std::size_t>(1, links) * std::uint64_t{channel.slot_bytes});
  if (per_link >= channel.slots) return channel.slots;
  if (per_link <= least) return least;
  return static_cast<std::uint32_t>(std::bit_floor(per_link));
}

Connections::Connections(verbs::Device& device, verbs::Bootstrap& boot,
                         const verbs::ChannelConfig& channel,
                         const verbs::EndpointOptions& endpoint, const ConnectionLimits& limits)
    : device_(device),
      boot_(boot),
      channel_(channel),
      endpoint_(endpoint),
      limits_(limits),
      by_rank_(static_cast<std::size_t>(boot.size()), nullptr) {
  limits_.max_peers = std::max(1, std::min(limits_.max_peers, boot.size() - 1));
  endpoint_.liveness = &boot;  // a shm handshake with a rank that died ends at once
  // Every link: its data and credit receives, its own signaled writes and room for probes.
  cq_ = device.create_completion_queue(
      limits_.max_peers * static_cast<int>(2 * channel_.slots + 16) + 64);
  hub_ = std::make_unique<verbs::ChannelHub>(*cq_);
  hub_->watch(boot);
  rendezvous_ = std::make_unique<verbs::Rendezvous>(boot);
  // A slot for each peer at least, so that every frame's grants fit.
  pool_ = std::make_unique<verbs::ReceivePool>(
      device, channel_.slot_bytes,
      std::max(limits_.ring_budget_bytes,
               std::uint64_t{channel_.slot_bytes} * static_cast<std::uint64_t>(limits_.max_peers)));
}

Connections::~Connections() = default;

std::size_t Connections::registered_bytes() const noexcept {
  std::size_t n = pool_->registered_bytes();
  for (const auto& l : links_)
    n += l->tx.registered_bytes() + l->rx.registered_bytes();
  return n;
}

std::size_t Connections::receive_bytes() const noexcept {
  std::size_t n = pool_->registered_bytes();
  for (const auto& l : links_)
    n += l->rx.registered_bytes();
  return n;
}

void Connections::prepare(std::span<const std::int32_t> peers, std::uint32_t frame,
                          Deadline deadline) {
  fresh_.clear();
  idle_.clear();
  for (const std::int32_t p : peers) {
    if (Link* l = find(p)) {
      l->last_used = frame;
    } else {
      fresh_.push_back(p);
    }
  }
  for (std::size_t i = 0; i < peers_.size(); ++i)
    if (frame - links_[i]->last_used > limits_.idle_frames) idle_.push_back(peers_[i]);
  if (peers_.size() - idle_.size() + fresh_.size() > static_cast<std::size_t>(limits_.max_peers)) {
    const std::string why =
        "rank " + std::to_string(boot_.rank()) + " frame " + std::to_string(frame) +
        ": its routes need " + std::to_string(peers_.size() - idle_.size() + fresh_.size()) +
        " connected peers, more than TW_MAX_PEERS = " + std::to_string(limits_.max_peers) +
        " (raise it, or lower TW_IDLE_FRAMES)";
    // The peers it was to connect to wait for its address: tell them now.
    for (const int p : fresh_)
      rendezvous_->post_failure(p, tag_of(frame, 0), why, Deadline::after(kTellTimeout));
    throw Error(why);
  }
  if (!idle_.empty()) close(idle_, deadline);
  if (fresh_.empty()) return;
  try {
    connect(fresh_, frame, deadline);
  } catch (const Error& e) {
    // Whoever still waits for this rank's half of a connection hears why
    // now, not at its deadline (a peer already past a step ignores the tag).
    for (const int p : fresh_)
      for (const std::uint32_t step : {0U, 1U})
        rendezvous_->post_failure(p, tag_of(frame, step), e.what(), Deadline::after(kTellTimeout));
    throw;
  }
}

void Connections::grant(std::span<const PeerPackets> inbound, std::uint32_t frame,
                        std::uint32_t tag) {
  for (const auto& l : links_) {
    l->tx.begin_epoch(frame);
    l->rx.revoke();
  }
  // Each sender wishes for a slot a message, as many as the channel keeps
  // in flight; the budget halves the largest wishes.
  wishes_.clear();
  for (const PeerPackets& in : inbound) {
    const Link* l = find(in.peer);
    if (l == nullptr || in.messages == 0)
      throw Error("rank " + std::to_string(boot_.rank()) + " frame " + std::to_string(frame) +
                  ": rank " + std::to_string(in.peer) + " is to send " +
                  std::to_string(in.messages) + " messages here, and is " +
                  (l == nullptr ? "not connected" : "granted none"));
    wishes_.push_back(std::min(l->rx.grant_cap(), std::bit_ceil(in.messages)));
  }
  const auto total =
      static_cast<std::uint32_t>(verbs::ReceivePool::fit(wishes_, pool_->budget_slots()));
  // Grown at once; shrunk only when a whole window of frames needed less
  // than half, so a scene that swings does not re-register every frame.
  // A rank that holds no links holds no pool.
  peak_slots_ = std::max(peak_slots_, total);
  if (++peak_frames_ >= std::max<std::uint32_t>(limits_.idle_frames, 1) || links_.empty()) {
    if (pool_->capacity() > 2 * peak_slots_ || links_.empty()) pool_->shrink_to(peak_slots_);
    peak_slots_ = total;
    peak_frames_ = 0;
  }
  pool_->reserve(total);
  std::uint32_t first = 0;
  std::size_t next = 0;  // inbound and peers_ both ascend
  for (std::size_t i = 0; i < peers_.size(); ++i) {
    Link& l = *links_[i];
    if (next < inbound.size() && inbound[next].peer == peers_[i]) {
      l.rx.grant(frame, first, wishes_[next], inbound[next].messages, tag);
      first += wishes_[next++];
    } else {
      l.rx.grant(frame, 0, 0, 0, tag);
    }
  }
  granted_bytes_ = std::uint64_t{first} * channel_.slot_bytes;
}

void Connections::wait(Deadline deadline, int peer, const char* what) {
  const Deadline slice = Deadline::after(verbs::kLivenessSlice);
  const verbs::Status st = hub_->wait(slice.at_ns() < deadline.at_ns() ? slice : deadline);
  if (st != verbs::Status::ok && st != verbs::Status::timeout)
    throw Error(std::string(what) + " rank " + std::to_string(peer) + ": " +
                verbs::describe(hub_->error()));
  if (st != verbs::Status::timeout) return;
  if (hub_->lost(peer))
    throw Error(std::string(what) + " rank " + std::to_string(peer) +
                ": peer lost: " + boot_.lost_reason(peer));
  if (deadline.expired())
    throw Error(std::string(what) + " rank " + std::to_string(peer) +
                ": deadline passed (is that rank alive and in the same frame?)");
}

void Connections::close(std::span<const int> idle, Deadline deadline) {
  for (const int p : idle) {
    Link& l = *find(p);
    if (const verbs::Status st = hub_->close(l.tx); st != verbs::Status::ok)
      throw Error("closing the idle connection with rank " + std::to_string(p) + ": " +
                  std::string(verbs::status_name(st)));
  }
  for (const int p : idle) {
    while (!hub_->closed_by(p))
      wait(deadline, p, "closing the idle connection with");
  }
  for (const int p : idle) {
    hub_->detach(p);
    by_rank_[static_cast<std::size_t>(p)] = nullptr;
    const auto at = std::lower_bound(peers_.begin(), peers_.end(), p) - peers_.begin();
    peers_.erase(peers_.begin() + at);
    links_.erase(links_.begin() + at);  // destroys the channels, then the endpoint
    ++closes_;
  }
  // What the closed endpoints queued before they went (a hang-up, a late
  // completion) is drained now, while nothing of theirs is attached.
  if (const verbs::Status st = hub_->progress(); st != verbs::Status::ok)
    throw Error("after closing idle connections: " + verbs::describe(hub_->error()));
}

void Connections::connect(std::span<const int> fresh, std::uint32_t frame, Deadline deadline) {
  // 1. Endpoints and their addresses, both ways; then each pair connects
  // (the shm handshake waits for the peer, which is here too by then).
  // A peer that fails here (lost, or gave up) does not stop the handshakes
  // with the others, which wait for ours: they finish, and then hear of the
  // failure in step 2's rendezvous (prepare() tells them).
  std::string failed;
  const auto attempt = [&failed](auto&& step) {
    try {
      step();
      return true;
    } catch (const Error& e) {
      if (failed.empty()) failed = e.what();
      return false;
    }
  };
  std::vector<std::unique_ptr<verbs::Endpoint>> eps;
  eps.reserve(fresh.size());
  std::vector<verbs::Blob> addresses(fresh.size());
  std::vector<std::uint8_t> posted(fresh.size(), 0);
  for (std::size_t i = 0; i < fresh.size(); ++i) {
    eps.push_back(device_.create_endpoint(*cq_, fresh[i], endpoint_));
    posted[i] = attempt(
        [&] { rendezvous_->post(fresh[i], tag_of(frame, 0), eps.back()->address(), deadline); });
  }
  for (std::size_t i = 0; i < fresh.size(); ++i)
    if (posted[i] != 0)
      attempt([&] { addresses[i] = rendezvous_->take(fresh[i], tag_of(frame, 0), deadline); });
  for (std::size_t i = 0; i < fresh.size(); ++i)
    if (!addresses[i].empty()) eps[i]->connect(addresses[i]);
  if (!failed.empty()) throw Error(failed);

  // 2. Channels: each side posts its receives before it hands out its ring,
  // so whoever holds the ring may write at once.
  // Each end sizes its own ring and staging by the links it will hold; the
  // channel's window is the smaller of the two ends' (verbs/channel.hpp).
  verbs::ChannelConfig sized = channel_;
  sized.slots = limits_.slots_for(peers_.size() + fresh.size(), channel_);
  if (sized.credit_batch > sized.slots) sized.credit_batch = sized.slots;
  std::vector<std::unique_ptr<Link>> made;
  made.reserve(fresh.size());
  for (std::size_t i = 0; i < fresh.size(); ++i) {
    made.push_back(std::make_unique<Link>(device_, std::move(eps[i]), sized, *pool_));
    rendezvous_->post(fresh[i], tag_of(frame, 1), channel_blob(*made.back()), deadline);
  }
  for (std::size_t i = 0; i < fresh.size(); ++i) {
    const int p = fresh[i];
    const verbs::Blob b = rendezvous_->take(p, tag_of(frame, 1), deadline);
    std::uint32_t ring_bytes = 0;
    if (b.size() >= sizeof(ring_bytes)) std::memcpy(&ring_bytes, b.data(), sizeof(ring_bytes));
    if (b.size() < sizeof(ring_bytes) + ring_bytes)
      throw Error("connecting to rank " + std::to_string(p) + ": a channel setup of " +
                  std::to_string(b.size()) + " bytes is malformed");
    const auto ring = std::span(b).subspan(sizeof(ring_bytes), ring_bytes);
    const auto credit = std::span(b).subspan(sizeof(ring_bytes) + ring_bytes);
    Link& l = *made[i];
    l.tx.connect(ring);
    l.rx.connect(credit);
    l.last_used = frame;
  }
  for (std::size_t i = 0; i < fresh.size(); ++i) {
    const int p = fresh[i];
    Link& l = *made[i];
    hub_->attach(l.tx);
    hub_->attach(l.rx);
    by_rank_[static_cast<std::size_t>(p)] = &l;
    const auto at = std::lower_bound(peers_.begin(), peers_.end(), p) - peers_.begin();
    peers_.insert(peers_.begin() + at, p);
    links_.insert(links_.begin() + at, std::move(made[i]));
    ++connects_;
  }
}

}  // namespace tw::pipeline
