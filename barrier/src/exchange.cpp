// Choosing and making the frame's record exchange (see exchange.hpp).
#include "tilewire/barrier/exchange.hpp"

#include <unistd.h>

#include <cstring>

#include "tilewire/barrier/dissemination_barrier.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/host.hpp"

namespace tw::barrier {

std::string_view exchange_name(ExchangeKind k) noexcept {
  switch (k) {
    case ExchangeKind::automatic:
      return "automatic";
    case ExchangeKind::tree:
      return "tree";
    case ExchangeKind::dissemination:
      return "dissemination";
  }
  return "?";
}

// The model is good to tens of percent (docs/PERFORMANCE.md, "Barrier at
// scale"): near a tie the tree stays, which is the better tested and the
// better on an oversubscribed host.
ExchangeKind choose_exchange(int n, int fanout, const ModelParams& p) {
  const double tree = model_tree_us(n, fanout, p, p.record_bytes);
  const double dissemination = model_dissemination_us(n, p, p.record_bytes);
  return dissemination < 0.8 * tree ? ExchangeKind::dissemination : ExchangeKind::tree;
}

ModelParams exchange_params(verbs::Transport transport) {
  ModelParams p = model_preset(transport == verbs::Transport::ibverbs ? "ib" : "shm");
  p.segment = 8192;  // the tree's default cut-through segment
  if (transport != verbs::Transport::ibverbs && verbs::oversubscribed()) {
    p.cores = static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
    p.switch_us = 5.0;  // fitted on this project's host (exchange_model.hpp)
  }
  return p;
}

namespace {

ExchangeKind from_environment(verbs::Device& device, int n, int fanout) {
  const std::string forced = core::knob_text_or("TW_EXCHANGE", "");
  if (forced == "tree") return ExchangeKind::tree;
  if (forced == "dissemination") return ExchangeKind::dissemination;
  return choose_exchange(n, fanout, exchange_params(device.transport()));
}

}  // namespace

MadeExchange make_exchange(verbs::Device& device, verbs::Bootstrap& boot, std::size_t record_bytes,
                           int fanout, ExchangeKind kind) {
  // Every rank must build the same one: rank 0's choice is the job's.
  const auto mine = static_cast<std::uint8_t>(
      kind == ExchangeKind::automatic ? from_environment(device, boot.size(), fanout) : kind);
  const auto all = boot.allgather(std::as_bytes(std::span(&mine, 1)));
  if (all.empty() || all[0].size() != 1) throw Error("record exchange: rank 0 sent no choice");
  std::uint8_t agreed = 0;
  std::memcpy(&agreed, all[0].data(), 1);
  MadeExchange m;
  m.kind = static_cast<ExchangeKind>(agreed);
  if (m.kind == ExchangeKind::dissemination)
    m.exchange = std::make_unique<DisseminationBarrier>(device, boot, record_bytes);
  else
    m.exchange = std::make_unique<TreeBarrier>(device, boot, record_bytes, fanout);
  return m;
}

}  // namespace tw::barrier
