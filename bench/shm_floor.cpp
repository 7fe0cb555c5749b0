// shm_floor: the physical floor of this machine for tw-pingpong's two jobs,
// with no library in the way. Two processes pinned to two cores share one
// mapping: latency is a flag ping-pong on one cache line; bandwidth is a
// memcpy into the shared mapping followed by a flag the peer answers
// (window 1). Same sizes, statistics and report as tw-pingpong.
#include <fmt/core.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include "cli.hpp"
#include "lap_clock.hpp"
#include "options.hpp"
#include "poll.hpp"
#include "poll_pauses.hpp"
#include "report.hpp"
#include "tilewire/core/clock.hpp"
#include "topology.hpp"
#include "touch.hpp"

namespace {

struct alignas(64) Line {
  std::atomic<std::uint64_t> value;
};
struct Shared {
  Line ping;  // written by rank 0
  Line pong;  // written by rank 1 (its own line, so the ack does not bounce the ping's)
  Line result_count;
  Line choice;  // rank 0's choice of pauses, seq << 2 | pauses (PollPauses::Share)
};

void spin_until(const std::atomic<std::uint64_t>& v, std::uint64_t want, int pauses) {
  if (!tw::bench::poll_until([&] { return v.load(std::memory_order_acquire) == want; }, [] {},
                             pauses, std::chrono::seconds(30))) {
    std::fputs("shm_floor: the other process did not answer within 30 s\n", stderr);
    _exit(1);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "shm_floor: raw shared-memory latency and copy bandwidth between two pinned processes"};
  tw::bench::BenchOptions opt;
  opt.size = 8;
  tw::bench::add_bench_options(app, opt, tw::bench::kSizes | tw::bench::kBandwidth);
  bool touch = false;
  app.add_flag("--touch", touch,
               "bandwidth: the receiver reads every byte of each message before it answers (as "
               "a compositing stage does)");
  tw::support::cli::harden(app, "shm_floor");
  CLI11_PARSE(app, argc, argv);
  const auto [size, iters, warmup, window, all, bw, json] = opt;

  const std::vector<std::size_t> sizes =
      all ? tw::bench::all_sizes() : std::vector<std::size_t>{size};
  std::size_t max_size = 0;
  for (auto s : sizes)
    max_size = std::max(max_size, s);
  const std::size_t bytes = sizeof(Shared) + 2 * max_size + 4096;
  void* mem = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (mem == MAP_FAILED) {
    std::perror("shm_floor: mmap");
    return 1;
  }
  auto* sh = new (mem) Shared{};
  std::byte* dst = static_cast<std::byte*>(mem) + 4096;
  std::byte* back = dst + max_size;  // latency: the reply's bytes
  std::vector<std::byte> src(max_size, std::byte{0x5a});
  // Results travel back from the measuring side over a pipe.
  int pipefd[2];
  if (pipe(pipefd) != 0) return 1;

  const pid_t child = fork();
  const int rank = child == 0 ? 1 : 0;
  std::string binding;
  try {
    binding = tw::support::bind_to_core(rank);
  } catch (const std::exception& e) {
    binding = std::string("unbound (") + e.what() + ")";
  }

  tw::bench::RunInfo info;
  info.program = "shm_floor";
  info.clock = tw::bench::lap_clock_line();
  if (!bw) info.poll = tw::bench::PollPauses::method();
  // Latency: each side copies the message into the other's view, then sets
  // its flag (as a write of that size each way). Bandwidth: the receiver
  // acknowledges each message without reading it.
  info.test = !bw     ? "memcpy + flag ping-pong (half round trip)"
              : touch ? "memcpy + flag bandwidth (window 1, the receiver reads every byte)"
                      : "memcpy + flag bandwidth (window 1, the receiver does not read the data)";
  info.transport = "raw shared memory (no library)";
  info.device = "MAP_SHARED anonymous mapping";
  info.mtu = "-";
  tw::bench::Json w;

  std::uint64_t seq = 0;
  for (std::size_t s : sizes) {
    tw::bench::PollPauses pauses =
        bw ? tw::bench::PollPauses()
           : tw::bench::PollPauses(
                 [&](int c) {
                   if (rank == 0) {
                     sh->choice.value.store(seq << 2 | static_cast<std::uint64_t>(c),
                                            std::memory_order_release);
                     return c;
                   }
                   std::uint64_t v = 0;
                   if (!tw::bench::poll_until(
                           [&] {
                             return (v = sh->choice.value.load(std::memory_order_acquire)) >> 2 ==
                                    seq;
                           },
                           [] {}, tw::bench::kPausesPerPoll, std::chrono::seconds(30))) {
                     std::fputs("shm_floor: no poll choice from the other process within 30 s\n",
                                stderr);
                     _exit(1);
                   }
                   return static_cast<int>(v & 3);
                 },
                 s);
    const std::size_t lead = pauses.lead() + warmup;
    std::vector<double> samples;
    samples.reserve(lead + iters);
    std::int64_t t_begin = 0;
    tw::bench::LapClock clock(samples, bw ? 1.0 : 2.0);
    for (std::size_t i = 0; i < lead + iters; ++i) {
      ++seq;
      if (i == lead) t_begin = tw::now_ns();
      if (rank == 0) {
        const int p = pauses.at(i, clock.lap());
        std::memcpy(dst, src.data(), s);
        sh->ping.value.store(seq, std::memory_order_release);
        spin_until(sh->pong.value, seq, p);
      } else {
        const int p = pauses.at(i);
        spin_until(sh->ping.value, seq, p);
        if (bw && touch) tw::bench::read_every_byte(dst, s);
        if (!bw) std::memcpy(back, src.data(), s);
        sh->pong.value.store(seq, std::memory_order_release);
      }
    }
    if (rank != 0) continue;
    clock.lap();
    const double seconds = static_cast<double>(tw::now_ns() - t_begin) / 1e9;
    const auto st = tw::bench::summarize(samples, lead);
    if (s == sizes.front()) {
      info.binding = "rank 0: " + binding + ", rank 1: core 1";
      info.extra = fmt::format("iterations {} (+{} warm-up dropped)", iters, warmup);
      if (json) {
        w = tw::bench::json_report(info);
      } else {
        tw::bench::print_header(info, bw);
      }
    }
    if (bw) {
      tw::bench::emit_bandwidth_row(w, json, s, iters, seconds, st);
    } else {
      tw::bench::emit_latency_row(w, json, s, iters, st, pauses.describe());
    }
  }
  if (rank == 1) _exit(0);
  int status = 0;
  waitpid(child, &status, 0);
  if (json) {
    fmt::print("{}\n", w.dump());
  } else {
    tw::bench::print_footer();
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : 1;
}
