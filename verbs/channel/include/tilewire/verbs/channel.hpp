// Channel: a one-directional stream of fixed-size slots in receiver-owned
// memory with credit-based flow control (docs/ARCHITECTURE.md, "The nouns").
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
//
// A pooled receiver (made with a ReceivePool) owns no ring: each frame
// (an epoch) it grants the sender a run of its rank's pool and the number
// of messages it expects (grant(), a GrantRecord written into the sender's
// memory), once everything of the last grant is consumed; the sender, told
// the epoch (begin_epoch()), writes only under that epoch's grant, slot
// (seq - first seq) % granted slots, and no more messages than granted.
// A grant of no messages tells the sender it is to send none. The record
// has one place in the sender's memory: a receiver grants epoch e + 1 only
// once the sender has seen e's (it has, when its messages under e have
// arrived; after a grant of none the pipeline's end-of-frame barrier says
// so).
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
#include "tilewire/verbs/receive_pool.hpp"

namespace tw::verbs {

struct ChannelConfig {
  // A channel used on its own (tile_stream, the benchmarks): 64 slots of
  // 32 KiB; both must be powers of two. The pipeline sizes its own from
  // its packet (PipelineConfig::channel_slots, 16, of a 64 KiB packet and
  // its headers: docs/PERFORMANCE.md). `slots` is this end's: a receiver's
  // ring, a sender's staging copies.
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
// nothing after it (see ChannelHub::close); with low bits n != 0 it tells
// the peer that rank n - 1 was lost (ChannelHub::abort). Data and credit
// immediates carry the low 30 bits of their counters.
inline constexpr std::uint32_t kCloseBit = 0x4000'0000U;
inline constexpr std::uint32_t kCounterImmMask = 0x3FFF'FFFFU;
// Both bits: a GrantRecord has landed in the sender's memory (the low 30
// bits: its epoch).
inline constexpr std::uint32_t kGrantImm = kCreditBit | kCloseBit;

// Wire format of a pooled receiver's grant, written 8 bytes into the
// sender's credit region.
struct GrantRecord {
  RemoteBuffer slots;      // the granted run of the receiver's pool
  std::uint64_t seq0;      // sequence number of the first message under it
  std::uint32_t epoch;     // the frame it is for
  std::uint32_t count;     // slots in the run, a power of two
  std::uint32_t messages;  // messages the receiver expects under it (0: none, no run)
  std::uint32_t tag;       // the receiver's word for the sender to check (a layout's checksum)
};
static_assert(sizeof(GrantRecord) == 56);
// A sender's credit region: the consumed counter, then the grant.
inline constexpr std::size_t kCreditRegionBytes = 8 + sizeof(GrantRecord);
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

  // Setup: our credit region and slot count for the receiver; then the
  // receiver's slot ring, which sets the window and sizes the staging copies,
  // or a pooled receiver's control words (the window comes with each grant).
  Blob blob() const;
  void connect(std::span<const std::byte> receiver_blob);

  // A pooled receiver: frame `epoch` starts here; until that epoch's grant
  // has arrived (maybe already) there is no credit. Unused otherwise.
  void begin_epoch(std::uint32_t epoch) noexcept;
  bool pooled() const noexcept { return pooled_; }
  // Pooled: the epoch's grant has arrived: the messages it allows (which
  // the sender may check against what it means to send) and its tag.
  bool granted() const noexcept { return granted_; }
  std::uint32_t granted_messages() const noexcept { return granted_ ? grant_.messages : 0; }
  std::uint32_t grant_tag() const noexcept { return grant_.tag; }
  // A grant whose first sequence number was not this sender's next one
  // (the two ends disagree on what was sent): the epoch stays without credit.
  bool refused_grant() const noexcept { return refused_; }

  std::size_t capacity() const noexcept { return config_.slot_bytes - sizeof(SlotHeader); }
  // The staging copies (once connected) and the credit word.
  std::size_t registered_bytes() const noexcept {
    return (staging_ ? staging_->size() : 0) + credit_->size();
  }
  int peer() const noexcept { return endpoint_.peer(); }
  // Slots in flight at most: the smaller of this end's and the ring's (0
  // before connect()).
  std::uint32_t window() const noexcept { return window_; }
  bool has_credit() const noexcept { return sent_ - consumed_ < window_ && sent_ - seq0_ < limit_; }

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
  void on_grant() noexcept;
  void adopt() noexcept;

  Device& device_;
  Endpoint& endpoint_;
  ChannelConfig config_;
  // staging_slots_ * slot_bytes from connect(), no key handed out (allocate_local)
  std::unique_ptr<MemoryRegion> staging_;
  // The words the receiver writes into (its consumed counter, a pooled
  // receiver's grant), in a region of their own: the one key of this sender
  // a receiver holds covers these kCreditRegionBytes.
  std::unique_ptr<MemoryRegion> credit_;
  RemoteBuffer ring_{};      // where messages go: the ring, or the live grant's run
  RemoteBuffer control_{};   // what probes and the close write to (never regranted)
  RemoteBuffer prepared_{};  // pooled: the runs prepare_writes() has mapped, as one range
  std::uint32_t ring_slots_ = 0, window_ = 0, staging_slots_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t consumed_ = 0;               // receiver's counter as last read from the credit word
  std::uint64_t seq0_ = 0;                   // first sequence number in the ring (a grant's)
  std::uint64_t limit_ = ~std::uint64_t{0};  // messages the live grant allows
  // Pooled: the epoch under way, and the last grant that arrived.
  bool pooled_ = false, began_ = false, grant_seen_ = false, granted_ = false, refused_ = false;
  std::uint32_t epoch_ = 0;
  GrantRecord grant_{};
};

struct Message {
  std::uint32_t tag = 0;
  std::uint64_t seq = 0;
  std::span<const std::byte> payload;
};

class ChannelReceiver {
 public:
  // With a ring of its own, `config.slots` long.
  ChannelReceiver(Device& device, Endpoint& endpoint, const ChannelConfig& config);
  // Pooled: messages land in runs of `pool` granted per epoch (grant()), at
  // most `config.slots` at a time; `pool` outlives the receiver.
  ChannelReceiver(Device& device, Endpoint& endpoint, const ChannelConfig& config,
                  ReceivePool& pool);
  ChannelReceiver(const ChannelReceiver&) = delete;
  ChannelReceiver& operator=(const ChannelReceiver&) = delete;

  Blob blob() const;
  void connect(std::span<const std::byte> sender_blob);

  int peer() const noexcept { return endpoint_.peer(); }
  // Its own ring (and control words), or a pooled receiver's control words alone.
  std::size_t registered_bytes() const noexcept { return memory_->size(); }
  std::uint32_t window() const noexcept { return window_; }  // as the sender's (0 before connect)

  // Pooled, at the start of epoch `epoch`, once connected and everything
  // granted before is consumed: slots [first, first + count) of the pool
  // (count a power of two, at most grant_cap(); 0 with no messages) for the
  // next `messages` messages, written to the sender with `tag`. Throws
  // tw::Error naming the peer.
  void grant(std::uint32_t epoch, std::uint32_t first, std::uint32_t count, std::uint32_t messages,
             std::uint32_t tag);
  // Pooled: no grant this epoch; a message that arrives anyway is corrupt().
  void revoke() noexcept { granted_ = false; }
  // The most slots a grant may give: as many as both ends keep in flight.
  std::uint32_t grant_cap() const noexcept { return std::min(config_.slots, sender_slots_); }
  bool pooled() const noexcept { return pool_ != nullptr; }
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

  void set_window(std::uint32_t slots) noexcept;

  Endpoint& endpoint_;
  ChannelConfig config_;
  ReceivePool* pool_ = nullptr;
  // Own ring: slots * slot_bytes, then the control words; pooled: the
  // control words alone (the consumed counter, then the grant being sent).
  std::unique_ptr<MemoryRegion> memory_;
  std::size_t control_ = 0;  // offset of the control words in memory_
  RemoteBuffer credit_word_{};
  std::uint32_t window_ = 0, batch_ = 1, sender_slots_ = 0;
  // Where seq lands: slots_ + ((seq - seq0_) & mask_) * slot_bytes.
  const std::byte* slots_ = nullptr;
  std::uint64_t mask_ = 0, seq0_ = 0;
  bool granted_ = false;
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

  // Tells the peer, out of band (no credit or grant needed), that rank
  // `lost` was lost; the peer's hub then reports it in aborted().
  Status abort(ChannelSender& s, int lost) noexcept;
  struct Abort {
    int from = -1;  // the peer that told us (-1: none has)
    int lost = -1;  // the rank it named
  };
  const Abort& aborted() const noexcept { return aborted_; }

  // Liveness probe: a zero-byte signaled write to the peer. On RC a peer
  // whose process died fails it with retry-exceeded; a channel that only
  // waits for credit has nothing else in flight that could fail.
  Status probe(ChannelSender& s) noexcept;
  Status probe(ChannelReceiver& r) noexcept;

  // The blocking helpers also fail as soon as the job's liveness knows the
  // peer lost (a killed peer on rxe fails no probe): Status::peer_lost.
  void watch(const Bootstrap& boot) noexcept { boot_ = &boot; }
  // The rank `peer` known lost by the watched job.
  bool lost(int peer) const noexcept { return boot_ != nullptr && boot_->is_lost(peer); }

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
  Abort aborted_{};
  const Bootstrap* boot_ = nullptr;  // watch()
};

}  // namespace tw::verbs
