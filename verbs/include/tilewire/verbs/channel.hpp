// Channel: a one-directional stream of fixed-size slots in receiver-owned
// memory with credit-based flow control (docs/ARCHITECTURE.md, "Channels").
//
// The sender writes slot seq % slots with write_with_imm (imm = seq); each
// slot starts with a SlotHeader stamped with the sequence. The receiver
// consumes in order and returns credits by writing its consumed counter into
// a word in the sender's memory (write_with_imm with the credit bit, so a
// sender without credit can sleep on its completion queue), once every
// `credit_batch` slots. A channel never overwrites an unconsumed slot.
//
// The two ends may hold different numbers of slots (each its own
// ChannelConfig::slots, a power of two): the sender writes ring slot
// seq % ring slots from staging slot seq % its own, and keeps at most the
// smaller of the two in flight (the window), which both ends learn from
// each other's blob; the receiver credits every quarter window.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::verbs {

struct ChannelConfig {
  // 64 slots of 32 KiB: a 16 KiB-packet pipeline keeps 4 frames' worth of
  // packets in flight per channel; both must be powers of two. `slots` is
  // this end's: a receiver's ring, a sender's staging copies.
  std::uint32_t slots = 64;
  std::uint32_t slot_bytes = 32768;  // header included
  std::uint32_t credit_batch = 0;    // 0: slots / 4

  void validate() const;  // throws tw::Error naming the bad field
  std::uint32_t batch() const noexcept {
    return credit_batch != 0 ? credit_batch : std::max(1U, slots / 4);
  }
};

// Wire format at the start of every slot.
struct SlotHeader {
  std::uint64_t seq;     // sequence number of this slot's message
  std::uint32_t length;  // payload bytes after the header
  std::uint32_t tag;     // caller's tag (tile id, message type)
};
static_assert(sizeof(SlotHeader) == 16);

inline constexpr std::uint32_t kCreditBit = 0x8000'0000U;
// A zero-byte write_with_imm with this bit closes the pair: the peer writes
// nothing after it (see ChannelHub::close). Data and credit immediates carry
// the low 30 bits of their counters.
inline constexpr std::uint32_t kCloseBit = 0x4000'0000U;
inline constexpr std::uint32_t kCounterImmMask = 0x3FFF'FFFFU;
// 250 ms: well above a round trip under software emulation (~20 us), short
// enough that a dead peer (RC retry-exceeded after ~0.5 s) is named in about
// a second.
inline constexpr std::chrono::milliseconds kProbeInterval{250};

class ChannelHub;

class ChannelSender {
 public:
  ChannelSender(Device& device, Endpoint& endpoint, const ChannelConfig& config);
  ChannelSender(const ChannelSender&) = delete;
  ChannelSender& operator=(const ChannelSender&) = delete;

  // Setup: our credit word and slot count for the receiver; then the
  // receiver's slot ring, which sets the window and sizes the staging copies.
  Blob blob() const;
  void connect(std::span<const std::byte> receiver_blob);

  std::size_t capacity() const noexcept { return config_.slot_bytes - sizeof(SlotHeader); }
  // The staging copies (once connected) and the credit word.
  std::size_t registered_bytes() const noexcept {
    return (staging_ ? staging_->size() : 0) + credit_->size();
  }
  int peer() const noexcept { return endpoint_.peer(); }
  // Slots in flight at most: the smaller of this end's and the ring's (0
  // before connect()).
  std::uint32_t window() const noexcept { return window_; }
  bool has_credit() const noexcept { return sent_ - consumed_ < window_; }

  // Zero-copy: the payload area of the next slot's staging copy (valid while
  // has_credit()), filled by the caller, then published with commit().
  std::span<std::byte> staging() noexcept;
  Status commit(std::uint32_t tag, std::size_t length) noexcept;
  // Copies `payload` into the next slot. Status::busy without credit,
  // Status::too_large when it does not fit a slot.
  Status try_send(std::uint32_t tag, std::span<const std::byte> payload) noexcept;

  std::uint64_t sent() const noexcept { return sent_; }

 private:
  friend class ChannelHub;
  void on_credit() noexcept;

  Device& device_;
  Endpoint& endpoint_;
  ChannelConfig config_;
  // window * slot_bytes from connect(), no key handed out (allocate_local)
  std::unique_ptr<MemoryRegion> staging_;
  // The word the receiver writes its consumed counter into, in a region of
  // its own: the one key of this sender a receiver holds covers 8 bytes.
  std::unique_ptr<MemoryRegion> credit_;
  RemoteBuffer ring_{};
  std::uint32_t ring_slots_ = 0, window_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t consumed_ = 0;  // receiver's counter as last read from the credit word
};

struct Message {
  std::uint32_t tag = 0;
  std::uint64_t seq = 0;
  std::span<const std::byte> payload;
};

class ChannelReceiver {
 public:
  ChannelReceiver(Device& device, Endpoint& endpoint, const ChannelConfig& config);
  ChannelReceiver(const ChannelReceiver&) = delete;
  ChannelReceiver& operator=(const ChannelReceiver&) = delete;

  Blob blob() const;
  void connect(std::span<const std::byte> sender_blob);

  int peer() const noexcept { return endpoint_.peer(); }
  std::size_t registered_bytes() const noexcept { return ring_->size(); }  // the slot ring
  std::uint32_t window() const noexcept { return window_; }  // as the sender's (0 before connect)
  // The oldest arrived, unreleased message; it stays valid until release().
  std::optional<Message> peek() const noexcept;
  // Frees the oldest slot; returns credit every credit_batch slots.
  Status release() noexcept;
  std::uint64_t consumed() const noexcept { return consumed_; }
  // Set when a slot's header did not carry the expected sequence number.
  bool corrupt() const noexcept { return corrupt_; }

 private:
  friend class ChannelHub;
  void on_data() noexcept { ++arrived_; }

  Endpoint& endpoint_;
  ChannelConfig config_;
  std::unique_ptr<MemoryRegion> ring_;  // slots * slot_bytes, then the consumed counter
  RemoteBuffer credit_word_{};
  std::uint32_t window_ = 0, batch_ = 1;
  std::uint64_t arrived_ = 0;
  std::uint64_t consumed_ = 0;
  std::uint64_t credited_ = 0;
  mutable bool corrupt_ = false;
};

// Polls one completion queue for the channels whose endpoints use it and
// routes each completion: data to the receiver from that peer, credits to the
// sender to that peer; every consumed receive is re-posted.
class ChannelHub {
 public:
  explicit ChannelHub(CompletionQueue& cq) : cq_(cq) {}
  void attach(ChannelSender& s);
  void attach(ChannelReceiver& r);

  // Handles what has completed; Status::ok or the first failure (see error()).
  Status progress() noexcept;
  // Blocks until at least one completion was handled or the deadline passed
  // (Status::timeout).
  Status wait(Deadline deadline) noexcept;
  // The completion that failed, for the caller's error message.
  const Completion& error() const noexcept { return error_; }

  // A clean close both sides agree on: each calls close() on its sender to
  // the peer, which writes nothing after it, then waits until closed_by()
  // the peer (the peer's close arrives after everything it wrote before, so
  // nothing is still on its way), then detach() both halves and destroys
  // the endpoint. Errors the endpoint reports meanwhile (a shm or loopback
  // peer that went first hangs up) are expected and not reported.
  Status close(ChannelSender& s) noexcept;
  bool closed_by(int peer) const noexcept {
    return peer >= 0 && static_cast<std::size_t>(peer) < routes_.size() &&
           routes_[static_cast<std::size_t>(peer)].peer_closed;
  }
  // Forgets the channels with `peer`; what its old endpoint still reports is ignored.
  void detach(int peer) noexcept;

  // Liveness probe: a zero-byte signaled write to the peer. On RC a peer
  // whose process died fails it with retry-exceeded; a channel that only
  // waits for credit has nothing else in flight that could fail.
  Status probe(ChannelSender& s) noexcept;
  Status probe(ChannelReceiver& r) noexcept;

  // The blocking helpers also fail as soon as the job's liveness knows the
  // peer lost (a killed peer on rxe fails no probe): Status::peer_lost.
  void watch(const Bootstrap& boot) noexcept { boot_ = &boot; }
  // The rank `peer` known lost by the watched job.
  bool lost(int peer) const noexcept { return boot_ != nullptr && boot_->lost_rank() == peer; }

  // Blocking helpers for simple users; they throw tw::Error naming the peer.
  // They probe the peer every kProbeInterval without progress.
  void send(ChannelSender& s, std::uint32_t tag, std::span<const std::byte> payload,
            Deadline deadline);
  Message receive(ChannelReceiver& r, Deadline deadline);

 private:
  Status handle(std::span<const Completion> batch) noexcept;
  struct Route {
    ChannelSender* sender = nullptr;
    ChannelReceiver* receiver = nullptr;
    Endpoint* endpoint = nullptr;
    bool closing = false;      // close() sent
    bool peer_closed = false;  // the peer's close arrived
    bool detached = false;     // detach(): nothing of it is live
  };
  CompletionQueue& cq_;
  std::vector<Route> routes_;  // by peer rank
  Completion error_{};
  const Bootstrap* boot_ = nullptr;  // watch()
};

}  // namespace tw::verbs
