// RecordExchange: what a frame needs of a barrier (an all-gather of one
// fixed-size record per rank, a plain barrier, and a way to tell everyone a
// rank was lost), with the two implementations behind it: the tree
// (TreeBarrier, best on one oversubscribed host) and the dissemination
// exchange (DisseminationBarrier, the one that scales to thousands of
// ranks). make_exchange() picks one by N from the exchange model.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "tilewire/barrier/exchange_model.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::barrier {

class RecordExchange {
 public:
  virtual ~RecordExchange() = default;
  // Plain barrier (throws tw::Error naming a lost rank or the peer that did
  // not answer by the deadline).
  virtual void wait(Deadline deadline) = 0;
  // Contributes `mine` and returns every rank's record in rank order, valid
  // until the next call returns.
  virtual std::span<const std::byte> exchange(std::span<const std::byte> mine,
                                              Deadline deadline) = 0;
  // A layer above found rank `lost` gone: tell the others (so ranks waiting
  // here learn its name, not their own deadline) and throw tw::Error.
  [[noreturn]] virtual void report_lost(int lost, const std::string& why) = 0;
  // What this rank holds for it: queue pairs (endpoints) and registered bytes.
  virtual int queue_pairs() const noexcept = 0;
  virtual std::size_t registered_bytes() const noexcept = 0;
};

enum class ExchangeKind : std::uint8_t { automatic, tree, dissemination };
std::string_view exchange_name(ExchangeKind k) noexcept;

// The model's pick for N ranks: the tree unless the dissemination exchange
// is predicted at least 20% faster with these figures.
ExchangeKind choose_exchange(int n, int fanout, const ModelParams& p);
// The figures the pipeline's choice uses for a transport: this host's shm
// hop with its cores shared when the ranks outnumber them, or a 1.5 us
// InfiniBand hop with a core per rank (the same on every rank).
ModelParams exchange_params(verbs::Transport transport);

// Collective. `kind` automatic: TW_EXCHANGE (tree | dissemination), else
// choose_exchange(); rank 0's choice is the job's. Returns the exchange and
// what it is.
struct MadeExchange {
  std::unique_ptr<RecordExchange> exchange;
  ExchangeKind kind = ExchangeKind::tree;
};
MadeExchange make_exchange(verbs::Device& device, verbs::Bootstrap& boot, std::size_t record_bytes,
                           int fanout, ExchangeKind kind = ExchangeKind::automatic);

}  // namespace tw::barrier
