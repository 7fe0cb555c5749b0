// Channel: credit-based slot stream over write_with_imm.
#include "tilewire/verbs/channel.hpp"

#include <atomic>
#include <bit>
#include <cstring>
#include <string>

namespace tw::verbs {
namespace {

constexpr std::uint64_t kDataRecvId = 1;    // wr_id of receives posted for slot arrivals
constexpr std::uint64_t kCreditRecvId = 2;  // wr_id of receives posted for credit messages
constexpr std::uint64_t kProbeWrId = 3;     // wr_id of liveness probes

// Credits in flight, a pooled receiver's one grant, an abort and the close.
std::uint32_t credit_receives(const ChannelConfig& c) {
  return c.slots / c.batch() + 4;
}

// A pooled receiver's blob: its control words, then this magic and its
// slot count.
constexpr std::uint32_t kPooledMagic = 0x4C4F4F50U;  // "POOL"

void append_u32(Blob& out, std::uint32_t v) {
  const auto at = out.size();
  out.resize(at + sizeof(v));
  std::memcpy(out.data() + at, &v, sizeof(v));
}

void post_receives(Endpoint& ep, std::uint64_t wr_id, std::uint32_t count) {
  for (std::uint32_t i = 0; i < count; ++i) {
    if (const Status st = ep.post_recv(wr_id, nullptr, 0, 0); st != Status::ok) {
      throw Error("channel with rank " + std::to_string(ep.peer()) +
                  ": cannot pre-post receives (" + std::string(status_name(st)) +
                  "; raise EndpointOptions::recv_depth above " + std::to_string(count) + ")");
    }
  }
}

}  // namespace

void ChannelConfig::validate() const {
  if (!std::has_single_bit(slots))
    throw Error("ChannelConfig: slots = " + std::to_string(slots) + " is not a power of two");
  if (!std::has_single_bit(slot_bytes) || slot_bytes < 64) {
    throw Error("ChannelConfig: slot_bytes = " + std::to_string(slot_bytes) +
                " is not a power of two >= 64");
  }
  if (batch() > slots) {
    throw Error("ChannelConfig: credit_batch = " + std::to_string(batch()) +
                " is larger than slots = " + std::to_string(slots));
  }
}

// ---- sender ----------------------------------------------------------------

ChannelSender::ChannelSender(Device& device, Endpoint& endpoint, const ChannelConfig& config)
    : device_(device), endpoint_(endpoint), config_(config) {
  config_.validate();
  credit_ = device.allocate(kCreditRegionBytes);
  post_receives(endpoint_, kCreditRecvId, credit_receives(config_));
}

Blob ChannelSender::blob() const {
  const auto b = credit_->remote().slice(0, kCreditRegionBytes).to_bytes();
  Blob out(b.begin(), b.end());
  append_u32(out, config_.slots);
  return out;
}

void ChannelSender::connect(std::span<const std::byte> receiver_blob) {
  constexpr std::size_t kWord = sizeof(RemoteBuffer);
  std::uint32_t magic = 0;
  if (receiver_blob.size() == kWord + 2 * sizeof(std::uint32_t))
    std::memcpy(&magic, receiver_blob.data() + kWord, sizeof(magic));
  if (magic == kPooledMagic) {
    // No ring until the first grant; staging as deep as this end allows.
    pooled_ = true;
    control_ = RemoteBuffer::from_bytes(receiver_blob.first(kWord));
    window_ = 0;
    limit_ = 0;
    staging_slots_ = config_.slots;
    staging_ = device_.allocate_local(std::size_t{staging_slots_} * config_.slot_bytes);
    endpoint_.prepare_writes(control_);
    return;
  }
  ring_ = RemoteBuffer::from_bytes(receiver_blob);
  control_ = ring_;
  const std::uint64_t slots = ring_.length / config_.slot_bytes;
  if (ring_.length % config_.slot_bytes != 0 || !std::has_single_bit(slots) ||
      slots > (std::uint64_t{1} << 30)) {
    throw Error("channel to rank " + std::to_string(peer()) + ": receiver's ring is " +
                std::to_string(ring_.length) + " bytes, not a power of two of this sender's " +
                std::to_string(config_.slot_bytes) + "-byte slots (both sides must use the " +
                "same slot size)");
  }
  ring_slots_ = static_cast<std::uint32_t>(slots);
  window_ = std::min(ring_slots_, config_.slots);
  staging_slots_ = window_;
  staging_ = device_.allocate_local(std::size_t{staging_slots_} * config_.slot_bytes);
  endpoint_.prepare_writes(ring_);
}

void ChannelSender::begin_epoch(std::uint32_t epoch) noexcept {
  if (!pooled_ || (began_ && epoch == epoch_)) return;
  began_ = true;
  epoch_ = epoch;
  window_ = 0;
  limit_ = 0;
  granted_ = false;
  if (grant_seen_ && grant_.epoch == epoch_) adopt();
}

void ChannelSender::on_grant() noexcept {
  // Stable: the receiver writes the next grant only after consuming what
  // this one allows, which we have not sent yet. The fence orders the copy
  // after the completion that announced the grant (polled just before).
  std::atomic_thread_fence(std::memory_order_acquire);
  std::memcpy(&grant_, credit_->data() + sizeof(std::uint64_t), sizeof(grant_));
  grant_seen_ = true;
  if (began_ && grant_.epoch == epoch_ && !granted_) adopt();
}

void ChannelSender::adopt() noexcept {
  grant_seen_ = false;
  const GrantRecord& g = grant_;
  const bool shaped = g.messages == 0
                          ? g.count == 0
                          : std::has_single_bit(g.count) &&
                                g.slots.length == std::uint64_t{g.count} * config_.slot_bytes;
  if (g.seq0 != sent_ || !shaped) {
    refused_ = true;
    return;
  }
  granted_ = true;
  if (g.messages == 0) return;  // told, and nothing to write
  ring_ = g.slots;
  ring_slots_ = g.count;
  seq0_ = sent_;
  consumed_ = sent_;
  limit_ = g.messages;
  window_ = std::min(ring_slots_, staging_slots_);
  // Mapping a run is worth doing once (shm: a page walk of the whole run),
  // not every frame the same slots come back.
  const bool known = ring_.rkey == prepared_.rkey && ring_.addr >= prepared_.addr &&
                     ring_.addr + ring_.length <= prepared_.addr + prepared_.length;
  if (known) return;
  endpoint_.prepare_writes(ring_);
  const bool touching = ring_.rkey == prepared_.rkey &&
                        ring_.addr <= prepared_.addr + prepared_.length &&
                        prepared_.addr <= ring_.addr + ring_.length;
  if (touching) {
    const std::uint64_t lo = std::min(ring_.addr, prepared_.addr);
    const std::uint64_t hi = std::max(ring_.addr + ring_.length, prepared_.addr + prepared_.length);
    prepared_ = ring_.slice(0, 0);
    prepared_.addr = lo;
    prepared_.length = hi - lo;
  } else {
    prepared_ = ring_;
  }
}

std::span<std::byte> ChannelSender::staging() noexcept {
  const std::size_t slot = (sent_ & (staging_slots_ - 1)) * config_.slot_bytes;
  return {staging_->data() + slot + sizeof(SlotHeader), capacity()};
}

Status ChannelSender::commit(std::uint32_t tag, std::size_t length) noexcept {
  if (length > capacity()) return Status::too_large;
  if (!has_credit()) return Status::busy;
  const std::size_t from = (sent_ & (staging_slots_ - 1)) * config_.slot_bytes;
  const std::size_t to = ((sent_ - seq0_) & (ring_slots_ - 1)) * config_.slot_bytes;
  const SlotHeader h{sent_, static_cast<std::uint32_t>(length), tag};
  std::memcpy(staging_->data() + from, &h, sizeof(h));
  const Status st =
      endpoint_.write_with_imm(0, *staging_, from, sizeof(SlotHeader) + length, ring_, to,
                               static_cast<std::uint32_t>(sent_ & kCounterImmMask), false);
  if (st == Status::ok) ++sent_;
  return st;
}

Status ChannelSender::try_send(std::uint32_t tag, std::span<const std::byte> payload) noexcept {
  if (payload.size() > capacity()) return Status::too_large;
  if (!has_credit()) return Status::busy;
  if (!payload.empty()) std::memcpy(staging().data(), payload.data(), payload.size());
  return commit(tag, payload.size());
}

void ChannelSender::on_credit() noexcept {
  // Written by the peer (NIC or shm copy) before the completion we just saw.
  const std::uint64_t c =
      std::atomic_ref<std::uint64_t>(*reinterpret_cast<std::uint64_t*>(credit_->data()))
          .load(std::memory_order_acquire);
  if (c > consumed_) consumed_ = c;
}

// ---- receiver --------------------------------------------------------------

ChannelReceiver::ChannelReceiver(Device& device, Endpoint& endpoint, const ChannelConfig& config)
    : endpoint_(endpoint), config_(config) {
  config_.validate();
  control_ = std::size_t{config_.slots} * config_.slot_bytes;
  memory_ = device.allocate(control_ + kCreditRegionBytes);
  slots_ = memory_->data();
  mask_ = config_.slots - 1;
  granted_ = true;
  post_receives(endpoint_, kDataRecvId, config_.slots);
}

ChannelReceiver::ChannelReceiver(Device& device, Endpoint& endpoint, const ChannelConfig& config,
                                 ReceivePool& pool)
    : endpoint_(endpoint), config_(config), pool_(&pool) {
  config_.validate();
  if (pool.slot_bytes() != config_.slot_bytes)
    throw Error("channel from rank " + std::to_string(peer()) + ": the receive pool's slots are " +
                std::to_string(pool.slot_bytes()) + " bytes, the channel's " +
                std::to_string(config_.slot_bytes));
  memory_ = device.allocate(kCreditRegionBytes);
  post_receives(endpoint_, kDataRecvId, config_.slots);
}

Blob ChannelReceiver::blob() const {
  if (pool_ == nullptr) {
    const auto b = memory_->remote().slice(0, control_).to_bytes();
    return Blob(b.begin(), b.end());
  }
  const auto b = memory_->remote().slice(0, kCreditRegionBytes).to_bytes();
  Blob out(b.begin(), b.end());
  append_u32(out, kPooledMagic);
  append_u32(out, config_.slots);
  return out;
}

void ChannelReceiver::connect(std::span<const std::byte> sender_blob) {
  constexpr std::size_t kWord = sizeof(RemoteBuffer);
  std::uint32_t sender_slots = 0;
  if (sender_blob.size() == kWord + sizeof(sender_slots))
    std::memcpy(&sender_slots, sender_blob.data() + kWord, sizeof(sender_slots));
  if (!std::has_single_bit(sender_slots)) {
    throw Error("channel from rank " + std::to_string(peer()) + ": the sender's blob of " +
                std::to_string(sender_blob.size()) + " bytes gives no power-of-two slot count");
  }
  credit_word_ = RemoteBuffer::from_bytes(sender_blob.first(kWord));
  if (credit_word_.length != kCreditRegionBytes) {
    throw Error("channel from rank " + std::to_string(peer()) + ": the sender's credit region is " +
                std::to_string(credit_word_.length) + " bytes, expected " +
                std::to_string(kCreditRegionBytes));
  }
  sender_slots_ = sender_slots;
  set_window(std::min(sender_slots, config_.slots));
  endpoint_.prepare_writes(credit_word_);
}

void ChannelReceiver::set_window(std::uint32_t slots) noexcept {
  window_ = slots;
  // ChannelConfig's rule, over the window rather than the ring.
  ChannelConfig windowed = config_;
  windowed.slots = window_;
  windowed.credit_batch = std::min(config_.credit_batch, window_);
  batch_ = windowed.batch();
}

void ChannelReceiver::grant(std::uint32_t epoch, std::uint32_t first, std::uint32_t count,
                            std::uint32_t messages, std::uint32_t tag) {
  const std::string who = "channel from rank " + std::to_string(peer()) + ": ";
  if (pool_ == nullptr) throw Error(who + "grant() on a receiver with a ring of its own");
  if (sender_slots_ == 0) throw Error(who + "grant() before connect()");
  if (arrived_ != consumed_)
    throw Error(who + std::to_string(arrived_ - consumed_) +
                " messages of its last grant are unconsumed; cannot grant epoch " +
                std::to_string(epoch));
  if ((messages == 0) != (count == 0) || (count != 0 && !std::has_single_bit(count)) ||
      count > grant_cap() || std::uint64_t{first} + count > pool_->capacity())
    throw Error(who + "a grant of " + std::to_string(count) + " slots at slot " +
                std::to_string(first) + " (at most " + std::to_string(grant_cap()) +
                ", a power of two, inside the pool's " + std::to_string(pool_->capacity()) + ")");
  seq0_ = consumed_;
  credited_ = consumed_;
  granted_ = count != 0;
  RemoteBuffer run{};
  if (granted_) {
    slots_ = pool_->slots_at(first);
    mask_ = count - 1;
    set_window(std::min(count, sender_slots_));
    run = pool_->remote(first, count);
  }
  const GrantRecord g{run, consumed_, epoch, count, messages, tag};
  // Stays untouched until the next grant, which the sender's messages
  // under this one precede, so the transfer has read it by then.
  std::memcpy(memory_->data() + control_ + sizeof(std::uint64_t), &g, sizeof(g));
  const Status st = endpoint_.write_with_imm(0, *memory_, control_ + sizeof(std::uint64_t),
                                             sizeof(g), credit_word_, sizeof(std::uint64_t),
                                             kGrantImm | (epoch & kCounterImmMask), false);
  if (st != Status::ok)
    throw Error(who + "sending the grant of epoch " + std::to_string(epoch) + ": " +
                std::string(status_name(st)));
}

std::optional<Message> ChannelReceiver::peek() const noexcept {
  if (arrived_ == consumed_) return std::nullopt;
  if (!granted_) {  // written outside any grant: where it landed is not ours to read
    corrupt_ = true;
    return std::nullopt;
  }
  const std::byte* slot = slots_ + ((consumed_ - seq0_) & mask_) * config_.slot_bytes;
  SlotHeader h{};
  std::memcpy(&h, slot, sizeof(h));
  if (h.seq != consumed_ || h.length > config_.slot_bytes - sizeof(SlotHeader)) {
    corrupt_ = true;
    return std::nullopt;
  }
  return Message{h.tag, h.seq, {slot + sizeof(SlotHeader), h.length}};
}

Status ChannelReceiver::release() noexcept {
  if (arrived_ == consumed_) return Status::out_of_range;
  ++consumed_;
  if (consumed_ - credited_ < batch_) return Status::ok;
  // The counter is the first control word; written inline, so later
  // increments cannot race the transfer.
  std::memcpy(memory_->data() + control_, &consumed_, sizeof(consumed_));
  const Status st = endpoint_.write_with_imm(
      0, *memory_, control_, sizeof(consumed_), credit_word_, 0,
      kCreditBit | static_cast<std::uint32_t>(consumed_ & kCounterImmMask), false);
  if (st == Status::ok) credited_ = consumed_;
  return st;
}

// ---- hub -------------------------------------------------------------------

void ChannelHub::attach(ChannelSender& s) {
  const auto p = static_cast<std::size_t>(s.peer());
  if (routes_.size() <= p) routes_.resize(p + 1);
  if (routes_[p].sender != nullptr)
    throw Error("ChannelHub: two senders to rank " + std::to_string(p));
  if (routes_[p].detached) routes_[p] = Route{};
  routes_[p].sender = &s;
  routes_[p].endpoint = &s.endpoint_;
}

void ChannelHub::attach(ChannelReceiver& r) {
  const auto p = static_cast<std::size_t>(r.peer());
  if (routes_.size() <= p) routes_.resize(p + 1);
  if (routes_[p].receiver != nullptr)
    throw Error("ChannelHub: two receivers from rank " + std::to_string(p));
  if (routes_[p].detached) routes_[p] = Route{};
  routes_[p].receiver = &r;
  routes_[p].endpoint = &r.endpoint_;
}

void ChannelHub::detach(int peer) noexcept {
  const auto p = static_cast<std::size_t>(peer);
  if (p >= routes_.size()) return;
  routes_[p] = Route{};
  routes_[p].detached = true;
}

Status ChannelHub::close(ChannelSender& s) noexcept {
  const auto p = static_cast<std::size_t>(s.peer());
  if (p < routes_.size()) routes_[p].closing = true;
  return s.endpoint_.write_with_imm(0, *s.credit_, 0, 0, s.control_, 0, kCloseBit, false);
}

Status ChannelHub::handle(std::span<const Completion> batch) noexcept {
  // Every completion of the batch is handled, a failure among them or not:
  // those after it have left the queue already, and a receive consumed but
  // not re-posted, or an arrival not counted, would be lost for good (a
  // closing pair's failure is not an error, and the hub goes on). The first
  // failure is the one returned and kept in error_.
  Status first = Status::ok;
  const auto fail = [&](const Completion& c) noexcept {
    if (first != Status::ok) return;
    error_ = c;
    first = c.status;
  };
  const auto repost = [&](Route& r, int peer, std::uint64_t wr_id) noexcept {
    if (const Status st = r.endpoint->post_recv(wr_id, nullptr, 0, 0); st != Status::ok)
      fail(repost_failure(peer, wr_id, st));
  };
  for (const Completion& c : batch) {
    const auto p = static_cast<std::size_t>(c.peer);
    Route* r = c.peer >= 0 && p < routes_.size() ? &routes_[p] : nullptr;
    if (!c.ok()) {
      if (r != nullptr && (r->detached || r->closing)) continue;  // a pair closing or closed
      fail(c);
      continue;
    }
    if (c.opcode != Opcode::recv_rdma_with_imm) continue;  // our own signaled writes
    if (r == nullptr || r->endpoint == nullptr) continue;
    if ((c.imm & kGrantImm) == kGrantImm) {
      if (r->sender != nullptr) r->sender->on_grant();
      repost(*r, c.peer, kCreditRecvId);
    } else if ((c.imm & kCloseBit) != 0 && (c.imm & kCounterImmMask) != 0) {
      if (aborted_.from < 0) aborted_ = {c.peer, static_cast<int>(c.imm & kCounterImmMask) - 1};
      repost(*r, c.peer, kCreditRecvId);
    } else if ((c.imm & kCloseBit) != 0) {
      r->peer_closed = true;  // its last message: nothing to re-post for
    } else if ((c.imm & kCreditBit) != 0) {
      if (r->sender != nullptr) r->sender->on_credit();
      repost(*r, c.peer, kCreditRecvId);
    } else {
      if (r->receiver != nullptr) r->receiver->on_data();
      repost(*r, c.peer, kDataRecvId);
    }
  }
  return first;
}

Status ChannelHub::progress() noexcept {
  Completion batch[32];
  for (;;) {
    const int n = cq_.poll(batch);
    if (n <= 0) return Status::ok;
    if (const Status st = handle({batch, static_cast<std::size_t>(n)}); st != Status::ok) return st;
  }
}

Status ChannelHub::wait(Deadline deadline) noexcept {
  Completion batch[32];
  const int n = cq_.wait(batch, deadline);
  if (n == 0) return Status::timeout;
  return handle({batch, static_cast<std::size_t>(n)});
}

Status ChannelHub::abort(ChannelSender& s, int lost) noexcept {
  if (lost < 0 || static_cast<std::uint32_t>(lost) >= kCounterImmMask) return Status::out_of_range;
  return s.endpoint_.write_with_imm(0, *s.credit_, 0, 0, s.control_, 0,
                                    kCloseBit | static_cast<std::uint32_t>(lost + 1), false);
}

Status ChannelHub::probe(ChannelSender& s) noexcept {
  return s.endpoint_.write(kProbeWrId, *s.credit_, 0, 0, s.control_, 0, true);
}

Status ChannelHub::probe(ChannelReceiver& r) noexcept {
  return r.endpoint_.write(kProbeWrId, *r.memory_, 0, 0, r.credit_word_, 0, true);
}

namespace {
// Waits up to the deadline in probe intervals, probing the peer after each
// interval without a completion.
template <typename Side>
Status wait_probing(ChannelHub& hub, Side& side, Deadline deadline) {
  std::int64_t probed = now_ns();
  for (;;) {
    const Deadline slice = Deadline::after(kLivenessSlice);
    const Status st = hub.wait(slice.at_ns() < deadline.at_ns() ? slice : deadline);
    if (st == Status::timeout && hub.lost(side.peer())) return Status::peer_lost;
    if (st != Status::timeout || deadline.expired()) return st;
    if (now_ns() - probed < std::chrono::nanoseconds(kProbeInterval).count()) continue;
    probed = now_ns();
    const Status p = hub.probe(side);
    if (p != Status::ok && p != Status::busy) return p;
  }
}

[[noreturn]] void fail(const ChannelHub& hub, Status st, const char* what, int peer) {
  if (st == Status::timeout) {
    throw Error(std::string("channel ") + what + " rank " + std::to_string(peer) +
                ": deadline passed (is that rank alive and making progress?)");
  }
  throw Error(
      std::string("channel ") + what + " rank " + std::to_string(peer) + ": " +
      (hub.error().status != Status::ok ? describe(hub.error()) : std::string(status_name(st))));
}
}  // namespace

void ChannelHub::send(ChannelSender& s, std::uint32_t tag, std::span<const std::byte> payload,
                      Deadline deadline) {
  if (payload.size() > s.capacity()) {
    throw Error("channel to rank " + std::to_string(s.peer()) + ": message of " +
                std::to_string(payload.size()) + " bytes is larger than a slot's " +
                std::to_string(s.capacity()) + " payload bytes");
  }
  for (;;) {
    if (const Status st = progress(); st != Status::ok) fail(*this, st, "to", s.peer());
    const Status st = s.try_send(tag, payload);
    if (st == Status::ok) return;
    if (st != Status::busy) fail(*this, st, "to", s.peer());
    if (const Status w = wait_probing(*this, s, deadline); w != Status::ok)
      fail(*this, w, "to", s.peer());
  }
}

Message ChannelHub::receive(ChannelReceiver& r, Deadline deadline) {
  for (;;) {
    if (const Status st = progress(); st != Status::ok) fail(*this, st, "from", r.peer());
    if (auto m = r.peek()) return *m;
    if (r.corrupt())
      throw Error("channel from rank " + std::to_string(r.peer()) + ": slot sequence mismatch");
    if (const Status w = wait_probing(*this, r, deadline); w != Status::ok)
      fail(*this, w, "from", r.peer());
  }
}

}  // namespace tw::verbs
