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

std::uint32_t credit_receives(const ChannelConfig& c) {
  return c.slots / c.batch() + 2;
}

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
  credit_ = device.allocate(sizeof(std::uint64_t));
  post_receives(endpoint_, kCreditRecvId, credit_receives(config_));
}

Blob ChannelSender::blob() const {
  const auto b = credit_->remote().slice(0, sizeof(std::uint64_t)).to_bytes();
  Blob out(b.begin(), b.end());
  append_u32(out, config_.slots);
  return out;
}

void ChannelSender::connect(std::span<const std::byte> receiver_blob) {
  ring_ = RemoteBuffer::from_bytes(receiver_blob);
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
  staging_ = device_.allocate_local(std::size_t{window_} * config_.slot_bytes);
  endpoint_.prepare_writes(ring_);
}

std::span<std::byte> ChannelSender::staging() noexcept {
  const std::size_t slot = (sent_ & (window_ - 1)) * config_.slot_bytes;
  return {staging_->data() + slot + sizeof(SlotHeader), capacity()};
}

Status ChannelSender::commit(std::uint32_t tag, std::size_t length) noexcept {
  if (length > capacity()) return Status::too_large;
  if (!has_credit()) return Status::busy;
  const std::size_t from = (sent_ & (window_ - 1)) * config_.slot_bytes;
  const std::size_t to = (sent_ & (ring_slots_ - 1)) * config_.slot_bytes;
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
  ring_ = device.allocate(std::size_t{config_.slots} * config_.slot_bytes + 64);
  post_receives(endpoint_, kDataRecvId, config_.slots);
}

Blob ChannelReceiver::blob() const {
  const auto b =
      ring_->remote().slice(0, std::uint64_t{config_.slots} * config_.slot_bytes).to_bytes();
  return Blob(b.begin(), b.end());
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
  if (credit_word_.length != sizeof(std::uint64_t)) {
    throw Error("channel from rank " + std::to_string(peer()) + ": the sender's credit word is " +
                std::to_string(credit_word_.length) + " bytes, expected 8");
  }
  window_ = std::min(sender_slots, config_.slots);
  // ChannelConfig's rule, over the window rather than the ring.
  ChannelConfig windowed = config_;
  windowed.slots = window_;
  windowed.credit_batch = std::min(config_.credit_batch, window_);
  batch_ = windowed.batch();
  endpoint_.prepare_writes(credit_word_);
}

std::optional<Message> ChannelReceiver::peek() const noexcept {
  if (arrived_ == consumed_) return std::nullopt;
  const std::byte* slot = ring_->data() + (consumed_ & (config_.slots - 1)) * config_.slot_bytes;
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
  // The counter lives after the ring; written inline, so later increments
  // cannot race the transfer.
  const std::size_t word = std::size_t{config_.slots} * config_.slot_bytes;
  std::memcpy(ring_->data() + word, &consumed_, sizeof(consumed_));
  const Status st = endpoint_.write_with_imm(
      0, *ring_, word, sizeof(consumed_), credit_word_, 0,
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
  return s.endpoint_.write_with_imm(0, *s.credit_, 0, 0, s.ring_, 0, kCloseBit, false);
}

Status ChannelHub::handle(std::span<const Completion> batch) noexcept {
  for (const Completion& c : batch) {
    const auto p = static_cast<std::size_t>(c.peer);
    Route* r = c.peer >= 0 && p < routes_.size() ? &routes_[p] : nullptr;
    if (!c.ok()) {
      if (r != nullptr && (r->detached || r->closing)) continue;  // a pair closing or closed
      error_ = c;
      return c.status;
    }
    if (c.opcode != Opcode::recv_rdma_with_imm) continue;  // our own signaled writes
    if (r == nullptr || r->endpoint == nullptr) continue;
    if ((c.imm & kCloseBit) != 0) {
      r->peer_closed = true;  // its last message: nothing to re-post for
    } else if ((c.imm & kCreditBit) != 0) {
      if (r->sender != nullptr) r->sender->on_credit();
      r->endpoint->post_recv(kCreditRecvId, nullptr, 0, 0);
    } else {
      if (r->receiver != nullptr) r->receiver->on_data();
      r->endpoint->post_recv(kDataRecvId, nullptr, 0, 0);
    }
  }
  return Status::ok;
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

Status ChannelHub::probe(ChannelSender& s) noexcept {
  return s.endpoint_.write(kProbeWrId, *s.credit_, 0, 0, s.ring_, 0, true);
}

Status ChannelHub::probe(ChannelReceiver& r) noexcept {
  return r.endpoint_.write(kProbeWrId, *r.ring_, 0, 0, r.credit_word_, 0, true);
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
