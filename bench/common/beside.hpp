// tilewire's side of ucx_pingpong --beside: tw-pingpong's latency loop on
// a tilewire transport, run in the same launch as UCX's, and the report of
// the two sides' blocks (ucx_pingpong.cpp says how they alternate).
#pragma once

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "poll.hpp"
#include "poll_pauses.hpp"
#include "report.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::bench {

inline const auto kBesideTimeout = std::chrono::seconds(30);

// --beside URI: UCX's latency loop and tilewire's (tw-pingpong's, on the
// transport URI names) in one launch, alternating in blocks. The host here
// places its two vCPUs anew at each launch (an 8-byte half round trip from
// 0.06 to 0.5 us, launch to launch, and steady within one), so launches
// interleaved still compare different placements; blocks of one launch
// share theirs. A cycle runs a block of each side at each count of pauses
// a poll PollPauses tries, the sides' order swapped every cycle; rank 0
// keeps each block's median and reports, per side and count, the median
// of those, and per cycle each side's best count against the other's.
class Beside {
 public:
  static constexpr std::size_t kBlock = 1000;
  // Cycles that give each side about `iters` measured iterations.
  static std::size_t cycles(std::size_t iters) {
    return std::max<std::size_t>(1, iters / (kBlock * PollPauses::kTried.size()));
  }

  Beside(const std::string& uri, const tw::verbs::BootstrapConfig& cfg, tw::verbs::Bootstrap& boot,
         std::size_t rx)
      : dev_(tw::verbs::Device::open(uri, {cfg.rank, cfg.job_key})),
        cq_(dev_->create_completion_queue(4096)),
        mesh_(*dev_, *cq_, boot, tw::verbs::Mesh::all_peers(boot)),
        ep_(mesh_.to(1 - boot.rank())),
        mr_(dev_->allocate(2 * rx)),
        rx_(rx) {
    cq_->set_spin_ns(INT64_MAX / 4);
    const auto rb = mr_->remote().to_bytes();
    peer_ = tw::verbs::RemoteBuffer::from_bytes(
        boot.allgather({rb.data(), rb.size()})[static_cast<std::size_t>(1 - boot.rank())]);
  }

  std::string device() const { return dev_->describe(); }

  // The message size of the round trips that follow (the target is made
  // once, as tw-pingpong makes it).
  void size(std::size_t s) {
    s_ = s;
    into_ = peer_.slice(rx_, s);
  }

  // One message each way, rank 0 first; `want` is the stamp in its last
  // byte.
  void round_trip(int rank, std::byte want, int pauses) {
    const volatile std::byte* last = mr_->data() + rx_ + s_ - 1;
    if (rank == 1) await_tw(last, want, pauses);
    mr_->data()[s_ - 1] = want;
    post();
    if (rank == 0) await_tw(last, want, pauses);
  }

 private:
  void await_tw(const volatile std::byte* at, std::byte want, int pauses) {
    if (!poll_until([&] { return *at == want; }, [] {}, pauses, kBesideTimeout))
      throw tw::Error(fmt::format("ucx_pingpong --beside: nothing from rank {} on {} within {} s",
                                  ep_.peer(), dev_->name(), kBesideTimeout.count()));
  }
  void post() {
    tw::verbs::Status st;
    while ((st = ep_.write(0, *mr_, 0, s_, into_, 0, false)) != tw::verbs::Status::ok) {
      if (st != tw::verbs::Status::busy)
        throw tw::Error(fmt::format("ucx_pingpong --beside: write of {} bytes on {}: {}", s_,
                                    dev_->name(), tw::verbs::status_name(st)));
      tw::verbs::Completion batch[16];
      const int n = cq_->poll(batch);
      for (int i = 0; i < n; ++i) {
        if (!batch[i].ok()) throw tw::Error("ucx_pingpong --beside: " + describe(batch[i]));
      }
    }
  }

  std::unique_ptr<tw::verbs::Device> dev_;
  std::unique_ptr<tw::verbs::CompletionQueue> cq_;
  tw::verbs::Mesh mesh_;
  tw::verbs::Endpoint& ep_;
  std::unique_ptr<tw::verbs::MemoryRegion> mr_;
  tw::verbs::RemoteBuffer peer_;
  tw::verbs::RemoteBuffer into_;
  std::size_t rx_;
  std::size_t s_ = 1;
};

// Rank 0's figures of one size under --beside.
struct BesideRow {
  // [side][count]: the medians of the blocks' median half round trips (us);
  // side 0 is UCX, 1 tilewire.
  std::array<std::array<double, PollPauses::kTried.size()>, 2> us{};
  std::vector<double> ratios;  // per cycle: tilewire's best count over UCX's
  std::size_t cycles = 0;
};

inline double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

inline void emit_beside_row(Json& doc, bool json, std::size_t bytes, const BesideRow& r) {
  const auto& counts = PollPauses::kTried;
  std::vector<double> sorted = r.ratios;
  std::ranges::sort(sorted);
  // The quantile `q` (nearest rank).
  const auto at = [&](double q) {
    if (sorted.empty()) return 0.0;
    const auto last = static_cast<double>(sorted.size() - 1);
    return sorted[static_cast<std::size_t>(std::lround(q * last))];
  };
  const double best[2] = {std::ranges::min(r.us[0]), std::ranges::min(r.us[1])};
  if (json) {
    Json row;
    row["bytes"] = bytes;
    row["cycles"] = r.cycles;
    row["pauses"] = counts;
    row["ucx_us"] = r.us[0];
    row["tilewire_us"] = r.us[1];
    row["ucx_best_us"] = best[0];
    row["tilewire_best_us"] = best[1];
    row["ratio_by_cycle"] = {{"p25", at(0.25)}, {"median", at(0.5)}, {"p75", at(0.75)}};
    doc["results"].push_back(row);
    return;
  }
  for (int side = 0; side < 2; ++side) {
    std::string line = fmt::format(" {:<7} {:<9}", bytes, side == 0 ? "UCX" : "tilewire");
    for (const double us : r.us[static_cast<std::size_t>(side)])
      line += fmt::format(" {:>10.4f}", us);
    fmt::print("{} {:>10.4f}\n", line, best[side]);
  }
  fmt::print(
      " {:<7} tilewire / UCX by cycle (each side's best count in the cycle), {} cycle{}: "
      "median {:.3f} (quartiles {:.3f} - {:.3f})\n",
      bytes, r.cycles, r.cycles == 1 ? "" : "s", at(0.5), at(0.25), at(0.75));
}

}  // namespace tw::bench
