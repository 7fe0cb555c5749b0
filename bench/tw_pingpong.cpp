// tw-pingpong: perftest-style latency and bandwidth between two ranks over the
// tilewire transport (run under tw-run -n 2). Latency is a write_with_imm
// ping-pong (half round trip reported, like ib_write_lat); bandwidth streams
// unsignaled writes and closes with a write_with_imm the peer acknowledges,
// so the clock stops only once every byte has landed.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "lap_clock.hpp"
#include "options.hpp"
#include "poll.hpp"
#include "poll_pauses.hpp"
#include "report.hpp"
#include "stream_clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/mesh.hpp"
#include "topology.hpp"
#include "touch.hpp"

namespace {

using namespace tw::verbs;
constexpr std::uint32_t kDoneImm = 0xd0e;
constexpr std::uint32_t kRecvDepth = 512;
const auto kTimeout = std::chrono::seconds(30);

// Waits for the next receive completion; reposts it. Send-side completions
// (only errors: every write here is unsignaled) become errors.
Completion next_recv(CompletionQueue& cq, Endpoint& ep) {
  for (;;) {
    Completion c;
    if (cq.wait({&c, 1}, tw::Deadline::after(kTimeout)) == 0) {
      throw tw::Error("tw-pingpong: nothing from rank " + std::to_string(ep.peer()) + " within " +
                      std::to_string(kTimeout.count()) + " s");
    }
    if (!c.ok()) throw tw::Error("tw-pingpong: " + describe(c));
    if (c.opcode != Opcode::recv_rdma_with_imm) continue;
    if (ep.post_recv(0, nullptr, 0, 0) != Status::ok)
      throw tw::Error("tw-pingpong: cannot repost a receive");
    return c;
  }
}

// After a post the endpoint did not take: throws unless the send queue was
// only full (busy), then drains the completion queue so that it has room.
void drain_after(CompletionQueue& cq, const Endpoint& ep, std::size_t len, Status st) {
  if (st != Status::busy)
    throw tw::Error(fmt::format("tw-pingpong: write of {} bytes to rank {}: {}", len, ep.peer(),
                                status_name(st)));
  Completion batch[16];
  const int n = cq.poll(batch);
  for (int i = 0; i < n; ++i) {
    if (!batch[i].ok()) throw tw::Error("tw-pingpong: " + describe(batch[i]));
  }
}

// A post the endpoint did not take: while the send queue is full (busy),
// drains the completion queue and posts again. Out of the loop's way, so
// that the loop's post costs what a user's call of Endpoint::write does.
[[gnu::noinline]] void post_write_again(CompletionQueue& cq, Endpoint& ep, const MemoryRegion& mr,
                                        std::size_t len, const RemoteBuffer& peer, bool with_imm,
                                        std::uint32_t imm, Status st) {
  while (st != Status::ok) {
    drain_after(cq, ep, len, st);
    st = with_imm ? ep.write_with_imm(0, mr, 0, len, peer, 0, imm, false)
                  : ep.write(0, mr, 0, len, peer, 0, false);
  }
}

// Posts, draining the completion queue while the send queue is full.
[[gnu::always_inline]] inline void post_write(CompletionQueue& cq, Endpoint& ep,
                                              const MemoryRegion& mr, std::size_t len,
                                              const RemoteBuffer& peer, bool with_imm,
                                              std::uint32_t imm) {
  const Status st = with_imm ? ep.write_with_imm(0, mr, 0, len, peer, 0, imm, false)
                             : ep.write(0, mr, 0, len, peer, 0, false);
  if (st != Status::ok) [[unlikely]]
    post_write_again(cq, ep, mr, len, peer, with_imm, imm, st);
}

// PollPauses::Share over the connection itself (idle peers take no part in
// it, as they would in a collective): rank 0 writes its count, tagged with
// the call's number `n` so that one call's is not taken for the last's,
// from a byte of its own that no message overwrites (a device may read it
// after the post returns) into the control byte of rank 1's region, which
// polls it. Both are between the same two iterations, so nothing else is
// in flight.
int share_pauses(CompletionQueue& cq, Endpoint& ep, MemoryRegion& mr, std::size_t control,
                 const RemoteBuffer& peer, int rank, unsigned n, int choice) {
  const unsigned tag = n % 63 + 1;  // 1..63, above the count's two bits
  if (rank == 0) {
    const std::size_t staging = control + 32;
    mr.data()[staging] = static_cast<std::byte>(tag << 2 | static_cast<unsigned>(choice));
    Status st;
    while ((st = ep.write(0, mr, staging, 1, peer.slice(control, 1), 0, false)) != Status::ok)
      drain_after(cq, ep, 1, st);
    return choice;
  }
  const volatile std::byte* at = mr.data() + control;
  if (!tw::bench::poll_until([&] { return static_cast<unsigned>(*at) >> 2 == tag; }, [] {},
                             tw::bench::kPausesPerPoll, kTimeout))
    throw tw::Error("tw-pingpong: no poll choice from rank 0 within " +
                    std::to_string(kTimeout.count()) + " s");
  return static_cast<int>(static_cast<unsigned>(*at) & 3U);
}

}  // namespace

// Only building the option table can throw outside main's try (std::bad_alloc),
// and terminating is then the right end.
// NOLINTNEXTLINE(bugprone-exception-escape)
int main(int argc, char** argv) {
  CLI::App app{
      "tw-pingpong: tilewire latency and bandwidth between two ranks (run under tw-run -n 2)"};
  tw::bench::BenchOptions opt;
  bool imm = false;
  std::string uri;
  double spin_us = -1;
  tw::bench::add_bench_options(app, opt,
                               tw::bench::kSizes | tw::bench::kBandwidth | tw::bench::kWindow);
  app.add_option("-d,--device", uri,
                 "transport URI (default: TW_TRANSPORT, else auto); a comma-separated list gives "
                 "rank r the r-th, "
                 "e.g. ibverbs:rxe0,ibverbs:rxe1");
  app.add_flag("--imm", imm,
               "latency with write_with_imm and a receive completion per message (default: plain "
               "writes, the "
               "receiver polls the last byte, as ib_write_lat does)");
  bool touch = false;
  app.add_flag("--touch", touch,
               "bandwidth: each message announced by its immediate, the receiver reads every byte "
               "and answers before the next (window 1, as shm_floor --bw --touch)");
  bool channel = false;
  app.add_flag("--channel", channel,
               "through a Channel (slot ring, credits, the hub's completion routing) instead of "
               "bare writes: latency is a message each way; --bw streams messages, the sender "
               "waiting for credit when the ring is full");
  bool idle_peers = false;
  app.add_flag("--idle-peers", idle_peers,
               "with more than 2 ranks: ranks 2.. connect to ranks 0 and 1 and then only wait "
               "(blocked), so the ping-pong runs with that many idle peers on its completion "
               "queue");
  app.add_option("--spin-us", spin_us,
                 "busy-poll this long before blocking (default: spin throughout; TW_SPIN_NS)");
  tw::support::cli::harden(app, "tw-pingpong");
  CLI11_PARSE(app, argc, argv);
  const auto [size, iters, warmup, window, all, bw, json] = opt;

  try {
    const BootstrapConfig cfg = BootstrapConfig::from_environment();
    if (cfg.size != 2 && !(idle_peers && cfg.size > 2)) {
      fmt::print(stderr,
                 "tw-pingpong: needs exactly 2 ranks, got {} (run: tw-run -n 2 tw-pingpong ...; "
                 "more with --idle-peers)\n",
                 cfg.size);
      return 2;
    }
    const bool idle = cfg.rank >= 2;  // --idle-peers: connected, never used
    Bootstrap boot(cfg);
    if (const auto comma = uri.find(','); comma != std::string::npos) {
      uri = cfg.rank == 0 ? uri.substr(0, comma) : uri.substr(comma + 1);
    }
    auto dev = Device::open(uri, DeviceOptions{cfg.rank, cfg.job_key});
    auto cq = dev->create_completion_queue(4096);
    // Two processes on two cores: spinning is the right wait. Oversubscribed
    // runs should pass --spin-us to give the core back.
    if (spin_us >= 0) {
      cq->set_spin_ns(static_cast<std::int64_t>(spin_us * 1000));
    } else if (!tw::core::knob_count("TW_SPIN_NS") && !(bw && cfg.rank == 1) && !idle) {
      // The passive side of a bandwidth run only waits for the final
      // immediate: it keeps the default (spin briefly, then block), so it
      // does not take a core from the device (rxe runs on the host's CPUs).
      cq->set_spin_ns(INT64_MAX / 4);
    }
    // Ranks 0 and 1 connect to everyone; idle ranks to those two.
    Mesh mesh(*dev, *cq, boot, idle ? std::vector<int>{0, 1} : Mesh::all_peers(boot),
              EndpointOptions{window, kRecvDepth});
    if (idle) {  // the same collectives as the two that measure, then wait
      if (channel) {
        (void)boot.alltoall(std::vector<Blob>(static_cast<std::size_t>(cfg.size)));
        (void)boot.alltoall(std::vector<Blob>(static_cast<std::size_t>(cfg.size)));
      }
      const auto rb = dev->allocate(64)->remote().to_bytes();
      (void)boot.allgather({rb.data(), rb.size()});
      const std::string mine = tw::support::current_binding();
      (void)boot.allgather({reinterpret_cast<const std::byte*>(mine.data()), mine.size()});
      const std::size_t rounds = all ? tw::bench::all_sizes().size() : 1;
      for (std::size_t i = 0; i <= rounds; ++i)
        boot.barrier();
      return 0;
    }
    Endpoint& ep = mesh.to(1 - cfg.rank);
    const std::vector<std::size_t> sizes = opt.sizes();
    const std::size_t max_size = std::ranges::max(sizes);
    // [0, rx): what we send; [rx, 2 rx): where the peer writes; at 2 rx the
    // peer's choice of pauses, at 2 rx + 32 ours for it (share_pauses).
    const std::size_t rx = (max_size + 4095) / 4096 * 4096;
    const std::size_t control = 2 * rx;
    auto mr = dev->allocate(control + 64);
    // A channel each way: its own rings and credit words, and its receives
    // (posted by the channel); the hub routes the completions.
    // 16 slots, fewer for large messages (at most 64 MiB a ring: -a goes to 8 MiB).
    ChannelConfig cc;
    cc.slot_bytes = std::max<std::uint32_t>(
        64, std::bit_ceil(static_cast<std::uint32_t>(max_size + sizeof(SlotHeader))));
    cc.slots = std::clamp<std::uint32_t>((64U << 20) / cc.slot_bytes, 2, 16);
    std::unique_ptr<ChannelSender> tx;
    std::unique_ptr<ChannelReceiver> crx;
    ChannelHub hub(*cq);
    if (channel) {
      tx = std::make_unique<ChannelSender>(*dev, ep, cc);
      crx = std::make_unique<ChannelReceiver>(*dev, ep, cc);
      std::vector<Blob> out(static_cast<std::size_t>(cfg.size));
      out[static_cast<std::size_t>(ep.peer())] = tx->blob();
      crx->connect(boot.alltoall(out)[static_cast<std::size_t>(ep.peer())]);
      out[static_cast<std::size_t>(ep.peer())] = crx->blob();
      tx->connect(boot.alltoall(out)[static_cast<std::size_t>(ep.peer())]);
      hub.attach(*tx);
      hub.attach(*crx);
      hub.watch(boot);
    } else {
      for (std::uint32_t i = 0; i < kRecvDepth; ++i)
        if (const Status st = ep.post_recv(0, nullptr, 0, 0); st != Status::ok)
          throw tw::Error("tw-pingpong: cannot post receive " + std::to_string(i) + " of " +
                          std::to_string(kRecvDepth) + ": " + std::string(status_name(st)));
    }
    const auto rb = mr->remote().to_bytes();
    const auto blobs = boot.allgather({rb.data(), rb.size()});
    const RemoteBuffer peer =
        RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - cfg.rank)]);

    const auto b = tw::core::knob_text("TW_BINDING");
    const std::string mine = b ? *b : tw::support::current_binding();
    const auto bindings =
        boot.allgather({reinterpret_cast<const std::byte*>(mine.data()), mine.size()});
    auto text = [](const Blob& x) {
      return std::string(reinterpret_cast<const char*>(x.data()), x.size());
    };

    tw::bench::RunInfo info;
    info.program = "tw-pingpong";
    info.test =
        channel && bw ? "Channel message bandwidth (credit every quarter ring; the receiver "
                        "releases each message)"
        : channel     ? "Channel message latency (slot write + completion + credit; half round "
                        "trip)"
        : bw && touch ? "RDMA_Write_With_Imm bandwidth, window 1, the receiver reads every byte"
        : bw          ? "RDMA_Write bandwidth (unidirectional; the receiver does not read the data)"
        : imm         ? "RDMA_Write_With_Imm latency, receive completions (half round trip)"
                      : "RDMA_Write latency, polling the last byte (half round trip)";
    info.transport = std::string(transport_name(dev->transport()));
    info.device = dev->describe();
    info.mtu = dev->limits().mtu != 0 ? std::to_string(dev->limits().mtu) : "- (shared memory)";
    info.binding = "rank 0: " + text(bindings[0]) + ", rank 1: " + text(bindings[1]);
    if (cfg.size > 2)
      info.binding += fmt::format("; {} idle peers on each side's completion queue", cfg.size - 2);
    if (!bw) info.clock = tw::bench::lap_clock_line();
    if (!bw && !imm && !channel) info.poll = tw::bench::PollPauses::method();
    info.extra =
        fmt::format("iterations {} (+{} warm-up dropped), {}, inline up to {} B", iters, warmup,
                    bw ? fmt::format("window {}", window) : std::string("spin then block"),
                    dev->limits().max_inline);
    if (channel) info.extra += fmt::format(", channel {} slots of {} B", cc.slots, cc.slot_bytes);
    const bool report = cfg.rank == 0;
    tw::bench::Json w;
    if (report && json) {
      w = tw::bench::json_report(info);
    }
    if (report && !json) tw::bench::print_header(info, bw);

    unsigned shares = 0;  // share_pauses calls so far
    for (const std::size_t s : sizes) {
      boot.barrier();
      std::vector<double> samples;
      samples.reserve(tw::bench::PollPauses::kTrials * tw::bench::PollPauses::kTrialIterations +
                      iters + warmup);
      if (channel) {
        // One deadline for the size (a clock read per call would show in
        // the latency): the timeout plus 100 us and 1 ns a byte a message.
        const tw::Deadline deadline = tw::Deadline::after(
            kTimeout + std::chrono::nanoseconds((iters + warmup) * (100'000 + s)));
        const std::span<const std::byte> payload{mr->data(), s};
        if (!bw) {
          tw::bench::LapClock clock(samples, 2.0);
          for (std::size_t i = 0; i < iters + warmup; ++i) {
            const auto tag = static_cast<std::uint32_t>(i);
            if (cfg.rank == 0) {
              clock.lap();
              hub.send(*tx, tag, payload, deadline);
              (void)hub.receive(*crx, deadline);
              if (crx->release() != Status::ok)
                throw tw::Error("tw-pingpong: credit return failed");
            } else {
              (void)hub.receive(*crx, deadline);
              if (crx->release() != Status::ok)
                throw tw::Error("tw-pingpong: credit return failed");
              hub.send(*tx, tag, payload, deadline);
            }
          }
          if (cfg.rank == 0) clock.lap();
          if (report)
            tw::bench::emit_latency_row(w, json, s, iters, tw::bench::summarize(samples, warmup));
          continue;
        }
        // Streaming: rank 0 sends as fast as credits allow; rank 1 takes
        // and releases each, then answers the last.
        const std::size_t n = iters + warmup;
        std::int64_t t0 = 0;
        std::int64_t last = 0;
        for (std::size_t i = 0; i < n; ++i) {
          if (cfg.rank == 0) {
            if (i == warmup) t0 = last = tw::now_ns();
            hub.send(*tx, static_cast<std::uint32_t>(i), payload, deadline);
            if (i >= warmup) {
              const std::int64_t t = tw::now_ns();
              samples.push_back(static_cast<double>(t - last) / 1000.0);
              last = t;
            }
          } else {
            (void)hub.receive(*crx, deadline);
            if (crx->release() != Status::ok) throw tw::Error("tw-pingpong: credit return failed");
          }
        }
        if (cfg.rank == 0) {
          (void)hub.receive(*crx, deadline);
          if (crx->release() != Status::ok) throw tw::Error("tw-pingpong: credit return failed");
        } else {
          hub.send(*tx, 0, payload.first(0), deadline);
        }
        if (report)
          tw::bench::emit_bandwidth_row(w, json, s, iters,
                                        static_cast<double>(tw::now_ns() - t0) / 1e9,
                                        tw::bench::summarize(samples));
        continue;
      }
      if (!bw && !imm) {
        // ib_write_lat's method: the last byte of each message carries a
        // stamp; the receiver spins on it in its own memory.
        volatile std::byte* flag = mr->data() + rx + s - 1;
        std::byte* stamp = mr->data() + s - 1;
        // Made once, as perftest makes its work request once: a target built
        // in the loop is read back by the post before its stores retire (a
        // failed store-to-load forward, 4 ns a post here).
        const RemoteBuffer into = peer.slice(rx, s);
        tw::bench::PollPauses pauses(
            [&](int choice) {
              return share_pauses(*cq, ep, *mr, control, peer, cfg.rank, shares++, choice);
            },
            s);
        auto await = [&](std::byte want, int p) {
          if (!tw::bench::poll_until([&] { return *flag == want; }, [] {}, p, kTimeout))
            throw tw::Error("tw-pingpong: nothing from rank " + std::to_string(1 - cfg.rank) +
                            " within " + std::to_string(kTimeout.count()) + " s");
        };
        tw::bench::LapClock clock(samples, 2.0);
        const std::size_t lead = pauses.lead() + warmup;
        for (std::size_t i = 0; i < lead + iters; ++i) {
          const auto want = static_cast<std::byte>(i % 255 + 1);
          if (cfg.rank == 0) {
            const int p = pauses.at(i, clock.lap());
            *stamp = want;
            post_write(*cq, ep, *mr, s, into, false, 0);
            await(want, p);
          } else {
            const int p = pauses.at(i);
            await(want, p);
            *stamp = want;
            post_write(*cq, ep, *mr, s, into, false, 0);
          }
        }
        if (cfg.rank == 0) clock.lap();
        if (report) {
          const auto st = tw::bench::summarize(samples, lead);
          tw::bench::emit_latency_row(w, json, s, iters, st, pauses.describe());
        }
        continue;
      }
      if (!bw) {
        tw::bench::LapClock clock(samples, 2.0);
        for (std::size_t i = 0; i < iters + warmup; ++i) {
          if (cfg.rank == 0) {
            clock.lap();
            post_write(*cq, ep, *mr, s, peer, true, static_cast<std::uint32_t>(i));
            next_recv(*cq, ep);
          } else {
            next_recv(*cq, ep);
            post_write(*cq, ep, *mr, s, peer, true, static_cast<std::uint32_t>(i));
          }
        }
        if (cfg.rank == 0) clock.lap();
        if (report) {
          const auto st = tw::bench::summarize(samples, warmup);
          tw::bench::emit_latency_row(w, json, s, iters, st);
        }
        continue;
      }
      if (touch) {
        // Bandwidth with the data used: one message at a time, each read
        // whole by the receiver before it answers.
        for (std::size_t i = 0; i < iters + warmup; ++i) {
          if (cfg.rank == 0) {
            const std::int64_t t0 = tw::now_ns();
            post_write(*cq, ep, *mr, s, peer, true, static_cast<std::uint32_t>(i));
            next_recv(*cq, ep);
            samples.push_back(static_cast<double>(tw::now_ns() - t0) / 1000.0);
          } else {
            next_recv(*cq, ep);
            tw::bench::read_every_byte(mr->data(), s);
            post_write(*cq, ep, *mr, 0, peer, true, static_cast<std::uint32_t>(i));
          }
        }
        if (report) {
          const auto st = tw::bench::summarize(samples, warmup);
          double total_us = 0;
          for (std::size_t i = warmup; i < samples.size(); ++i)
            total_us += samples[i];
          tw::bench::emit_bandwidth_row(w, json, s, iters, total_us / 1e6, st);
        }
        continue;
      }
      // Bandwidth: warm-up rounds first (page faults, caches), then the timed round.
      double seconds = 0;
      for (int round = 0; round < 2; ++round) {
        const std::size_t n = round == 0 ? std::max<std::size_t>(warmup, 1) : iters;
        samples.clear();
        if (cfg.rank == 0) {
          const std::int64_t t0 = tw::now_ns();
          tw::bench::StreamClock clock(samples, n, t0);
          for (std::size_t i = 0; i < n; ++i) {
            post_write(*cq, ep, *mr, s, peer, false, 0);
            clock.posted(i);
          }
          post_write(*cq, ep, *mr, 0, peer, true, kDoneImm);
          next_recv(*cq, ep);
          seconds = static_cast<double>(tw::now_ns() - t0) / 1e9;
        } else {
          const Completion c = next_recv(*cq, ep);
          if (c.imm != kDoneImm)
            throw tw::Error("tw-pingpong: unexpected immediate in bandwidth test");
          post_write(*cq, ep, *mr, 0, peer, true, kDoneImm);
        }
      }
      if (report) {
        const auto st = tw::bench::summarize(samples);
        tw::bench::emit_bandwidth_row(w, json, s, iters, seconds, st);
      }
    }
    boot.barrier();
    if (report && json) {
      fmt::print("{}\n", w.dump());
    }
    if (report && !json) tw::bench::print_footer();
  } catch (const std::exception& e) {
    fmt::print(stderr, "tw-pingpong: {}\n", e.what());
    return 1;
  }
  return 0;
}
