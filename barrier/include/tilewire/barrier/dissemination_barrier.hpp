// DisseminationBarrier: ceil(log2 N) rounds, and with records, the
// all-gather of Bruck et al. in the same rounds (docs/ARCHITECTURE.md, "One frame").
//
// In round j rank r writes to r + 2^j and waits for r - 2^j. With records,
// what it writes is every record it holds: after round j a rank has the
// min(2^(j+1), N) records that end at its own (mod N), so the last round
// leaves every rank with the whole table, and the table is the barrier. A
// record lands at its rank's place in the receiver's table (a block that
// wraps past rank N - 1 is two writes), so the table needs no rotation.
//
// Beside the tree: every rank's inbound link carries the table once and the
// rounds are log2 N hops one way, where the tree goes up and down and a
// parent sends the table to each child, so it is the exchange that scales to
// thousands of ranks (docs/PERFORMANCE.md, "Barrier at scale"). The tree stays
// the default on one host: fewer scheduler hand-offs when ranks outnumber cores.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "tilewire/barrier/exchange.hpp"
#include "tilewire/barrier/record_size.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::barrier {

class DisseminationBarrier final : public RecordExchange {
 public:
  // Collective: every rank of `boot` constructs it with the same
  // record_bytes (0: barrier only; at most kMaxRecordBytes).
  DisseminationBarrier(verbs::Device& device, verbs::Bootstrap& boot, std::size_t record_bytes = 0);
  ~DisseminationBarrier() override;

  // Returns once every rank has arrived (throws tw::Error naming a lost
  // rank, or the rank that did not signal by the deadline).
  void wait(Deadline deadline) override;
  // Barrier with exchange: contributes `mine` (record_bytes) and returns the
  // table of all records in rank order, valid until the next call returns.
  std::span<const std::byte> exchange(std::span<const std::byte> mine, Deadline deadline) override;
  // Tells every rank it sends to (each forwards once, so the word reaches
  // all ranks in ceil(log2 N) hops) and throws.
  [[noreturn]] void report_lost(int lost, const std::string& why) override { abort(lost, why); }
  int queue_pairs() const noexcept override { return static_cast<int>(mesh_->peers().size()); }
  std::size_t registered_bytes() const noexcept override {
    return table_[0]->size() + table_[1]->size();
  }

  int rounds() const noexcept { return rounds_; }
  std::uint64_t epoch() const noexcept { return epoch_; }

 private:
  void run(std::span<const std::byte> mine, Deadline deadline);
  void take(const verbs::Completion& c);
  bool needed(int peer) const noexcept;
  // Tells the neighbours and throws: "peer lost: rank `lost` was lost (why)",
  // or without "peer lost" when this rank only gave up at its deadline.
  [[noreturn]] void abort(int lost, const std::string& why, bool timed_out = false);
  [[noreturn]] void abort_for(const verbs::Completion& failed);

  verbs::Bootstrap& boot_;
  std::size_t record_bytes_;
  int rounds_ = 0;
  std::unique_ptr<verbs::CompletionQueue> cq_;
  std::unique_ptr<verbs::Mesh> mesh_;
  std::unique_ptr<verbs::MemoryRegion> table_[2];   // by epoch parity: N records (or 64 B)
  std::vector<verbs::RemoteBuffer> peer_table_[2];  // by rank
  std::uint64_t epoch_ = 0;
  std::vector<int> arrived_;  // [parity * 32 + round]
  bool aborted_ = false;      // this rank has told its peers of a loss
  int round_ = 0;             // the round this rank is in
  int parity_ = 0;            // and its epoch's parity
  int gone_ = -1;             // a peer whose connection failed while not needed
  std::string gone_why_;
};

}  // namespace tw::barrier
