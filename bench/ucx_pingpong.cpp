// ucx_pingpong: the UCX peer of tw-pingpong (run under tw-run -n 2, as
// tw-pingpong is): the same latency, bandwidth and touched-bandwidth tests
// over UCP one-sided puts, with the same statistics and report, so the
// side-by-side scripts compare like with like. ucx_perftest has the latency
// and plain bandwidth tests but no mode where the receiver reads what it
// got; this program has all three. UCX picks its transports from UCX_TLS
// (sm,self on one host; rc_verbs on an RDMA device), as ucx_perftest does.
// The worker addresses and remote keys travel over tilewire's bootstrap,
// which is setup only: every timed byte goes through UCX, except under
// --beside, which runs tilewire's latency loop too, in the same launch
// (Beside, in common/beside.hpp, says why).
#include <fmt/core.h>
#include <fmt/ranges.h>
#include <ucp/api/ucp.h>
#include <CLI/CLI.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "beside.hpp"
#include "cli.hpp"
#include "lap_clock.hpp"
#include "options.hpp"
#include "poll.hpp"
#include "poll_pauses.hpp"
#include "report.hpp"
#include "stream_clock.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "topology.hpp"
#include "touch.hpp"

namespace {

using tw::bench::Beside;
using tw::bench::BesideRow;
using tw::verbs::Blob;
const auto kTimeout = std::chrono::seconds(30);

void check(ucs_status_t st, const char* what) {
  if (st != UCS_OK)
    throw tw::Error(fmt::format("ucx_pingpong: {}: {}", what, ucs_status_string(st)));
}

// One UCP object each, released in reverse order of creation.
struct Context {
  ucp_context_h h = nullptr;
  Context() {
    ucp_config_t* config = nullptr;
    check(ucp_config_read(nullptr, nullptr, &config), "ucp_config_read");
    ucp_params_t p{};
    p.field_mask = UCP_PARAM_FIELD_FEATURES;
    p.features = UCP_FEATURE_RMA;
    const ucs_status_t st = ucp_init(&p, config, &h);
    ucp_config_release(config);
    check(st, "ucp_init");
  }
  ~Context() { ucp_cleanup(h); }
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
};

struct Worker {
  ucp_worker_h h = nullptr;
  explicit Worker(ucp_context_h ctx) {
    ucp_worker_params_t p{};
    p.field_mask = UCP_WORKER_PARAM_FIELD_THREAD_MODE;
    p.thread_mode = UCS_THREAD_MODE_SINGLE;
    check(ucp_worker_create(ctx, &p, &h), "ucp_worker_create");
  }
  ~Worker() { ucp_worker_destroy(h); }
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;
};

// Waits for a request ucp_*_nbx returned (nothing to wait for if it
// completed in place), progressing the worker.
void wait_request(ucp_worker_h worker, ucs_status_ptr_t r, const char* what) {
  if (r == nullptr) return;
  if (UCS_PTR_IS_ERR(r)) check(UCS_PTR_STATUS(r), what);
  const std::int64_t give_up = tw::now_ns() + std::chrono::nanoseconds(kTimeout).count();
  ucs_status_t st;
  while ((st = ucp_request_check_status(r)) == UCS_INPROGRESS) {
    ucp_worker_progress(worker);
    if (tw::now_ns() > give_up) {
      ucp_request_free(r);
      throw tw::Error(fmt::format("ucx_pingpong: {} not done within {} s", what, kTimeout.count()));
    }
  }
  ucp_request_free(r);
  check(st, what);
}

struct Endpoint {
  ucp_ep_h h = nullptr;
  ucp_worker_h worker;
  explicit Endpoint(ucp_worker_h w, const ucp_ep_params_t& p) : worker(w) {
    check(ucp_ep_create(w, &p, &h), "ucp_ep_create");
  }
  ~Endpoint() {
    ucp_request_param_t p{};
    p.op_attr_mask = UCP_OP_ATTR_FIELD_FLAGS;
    p.flags = UCP_EP_CLOSE_FLAG_FORCE;  // the peer may already be gone
    try {
      wait_request(worker, ucp_ep_close_nbx(h, &p), "ucp_ep_close_nbx");
    } catch (const std::exception&) {  // nothing more to do at teardown
    }
  }
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;
};

// Client-server endpoints through a connection manager (rdmacm on an RDMA
// device): what UCX needs where its worker-address wire-up has no auxiliary
// transport, as on soft-RoCE, where ud_verbs times out.
struct Listener {
  ucp_listener_h h = nullptr;
  ucp_conn_request_h request = nullptr;
  Listener(ucp_worker_h w, const sockaddr_in& at) {
    ucp_listener_params_t p{};
    p.field_mask = UCP_LISTENER_PARAM_FIELD_SOCK_ADDR | UCP_LISTENER_PARAM_FIELD_CONN_HANDLER;
    p.sockaddr.addr = reinterpret_cast<const sockaddr*>(&at);
    p.sockaddr.addrlen = sizeof(at);
    p.conn_handler.cb = [](ucp_conn_request_h r, void* self) {
      static_cast<Listener*>(self)->request = r;
    };
    p.conn_handler.arg = this;
    check(ucp_listener_create(w, &p, &h), "ucp_listener_create");
  }
  std::uint16_t port() const {
    ucp_listener_attr_t a{};
    a.field_mask = UCP_LISTENER_ATTR_FIELD_SOCKADDR;
    check(ucp_listener_query(h, &a), "ucp_listener_query");
    return ntohs(reinterpret_cast<const sockaddr_in*>(&a.sockaddr)->sin_port);
  }
  ~Listener() { ucp_listener_destroy(h); }
  Listener(const Listener&) = delete;
  Listener& operator=(const Listener&) = delete;
};

sockaddr_in ipv4(const std::string& text, std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (inet_pton(AF_INET, text.c_str(), &a.sin_addr) != 1)
    throw tw::Error("ucx_pingpong: '" + text + "' is not an IPv4 address");
  return a;
}

struct Memory {
  ucp_context_h ctx;
  ucp_mem_h h = nullptr;
  std::byte* base = nullptr;
  std::size_t length = 0;
  Memory(ucp_context_h c, std::size_t bytes) : ctx(c), length(bytes) {
    ucp_mem_map_params_t p{};
    p.field_mask = UCP_MEM_MAP_PARAM_FIELD_LENGTH | UCP_MEM_MAP_PARAM_FIELD_FLAGS;
    p.length = bytes;
    p.flags = UCP_MEM_MAP_ALLOCATE;  // UCX's own memory, as ucx_perftest uses
    check(ucp_mem_map(ctx, &p, &h), "ucp_mem_map");
    ucp_mem_attr_t a{};
    a.field_mask = UCP_MEM_ATTR_FIELD_ADDRESS;
    check(ucp_mem_query(h, &a), "ucp_mem_query");
    base = static_cast<std::byte*>(a.address);
    std::memset(base, 0, bytes);
  }
  ~Memory() { ucp_mem_unmap(ctx, h); }
  Memory(const Memory&) = delete;
  Memory& operator=(const Memory&) = delete;
};

struct RemoteKey {
  ucp_rkey_h h = nullptr;
  RemoteKey(ucp_ep_h ep, const Blob& packed) {
    check(ucp_ep_rkey_unpack(ep, packed.data(), &h), "ucp_ep_rkey_unpack");
  }
  ~RemoteKey() { ucp_rkey_destroy(h); }
  RemoteKey(const RemoteKey&) = delete;
  RemoteKey& operator=(const RemoteKey&) = delete;
};

Blob to_blob(const void* p, std::size_t n) {
  const auto* b = static_cast<const std::byte*>(p);
  return Blob(b, b + n);
}

// A put of `len` bytes from `src` to the peer's buffer at `offset`.
struct Link {
  ucp_worker_h worker;
  ucp_ep_h ep;
  ucp_rkey_h rkey;
  std::uint64_t remote_base;

  ucs_status_ptr_t put(const std::byte* src, std::size_t len, std::size_t offset) const {
    ucp_request_param_t p{};
    return ucp_put_nbx(ep, src, len, remote_base + offset, rkey, &p);
  }
  void put_now(const std::byte* src, std::size_t len, std::size_t offset) const {
    wait_request(worker, put(src, len, offset), "ucp_put_nbx");
  }
  void fence() const { check(ucp_worker_fence(worker), "ucp_worker_fence"); }
  void flush() const {
    ucp_request_param_t p{};
    wait_request(worker, ucp_worker_flush_nbx(worker, &p), "ucp_worker_flush_nbx");
  }
};

// Polls a byte or word of our own memory until it holds `want`, in
// tw-pingpong's loop (poll.hpp), progressing the worker between polls (as
// ucx_perftest's put tests do: a transport that emulates puts in software
// lands them only while the target progresses).
template <typename T>
void await(ucp_worker_h worker, const volatile T* at, T want, int peer,
           int pauses = tw::bench::pauses_per_poll()) {
  if (!tw::bench::poll_until([&] { return *at == want; }, [&] { ucp_worker_progress(worker); },
                             pauses, kTimeout))
    throw tw::Error(
        fmt::format("ucx_pingpong: nothing from rank {} within {} s", peer, kTimeout.count()));
}

}  // namespace

// Only building the option table can throw outside main's try (std::bad_alloc),
// and terminating is then the right end.
// NOLINTNEXTLINE(bugprone-exception-escape)
int main(int argc, char** argv) {
  CLI::App app{
      "ucx_pingpong: UCX (UCP put) latency and bandwidth between two ranks (run under "
      "tw-run -n 2)"};
  tw::bench::BenchOptions opt;
  tw::bench::add_bench_options(app, opt,
                               tw::bench::kSizes | tw::bench::kBandwidth | tw::bench::kWindow);
  bool touch = false;
  app.add_flag("--touch", touch,
               "bandwidth: each message followed (after a fence) by a flag word, the receiver "
               "reads every byte and answers before the next (window 1, as tw-pingpong --bw "
               "--touch)");
  std::string server, client;
  app.add_option("--server", server,
                 "connect through UCX's connection manager (rdmacm on an RDMA device) instead "
                 "of exchanging worker addresses: rank 0 listens on this IPv4 address");
  app.add_option("--client", client, "with --server: rank 1's own address (which device it uses)");
  std::string beside;
  app.add_option("--beside", beside,
                 "latency: tilewire's loop (tw-pingpong's, on this transport URI, e.g. shm, or "
                 "a comma-separated pair as tw-pingpong's -d) "
                 "beside UCX's in this launch, alternating in blocks of " +
                     std::to_string(Beside::kBlock) +
                     " iterations at each count of pauses a poll; -n is each side's total");
  tw::support::cli::harden(app, "ucx_pingpong");
  CLI11_PARSE(app, argc, argv);
  const auto [size, iters, warmup, window, all, bw, json] = opt;
  if (!beside.empty() && bw) {
    fmt::print(stderr, "ucx_pingpong: --beside is a latency mode (no --bw)\n");
    return 2;
  }

  try {
    const tw::verbs::BootstrapConfig cfg = tw::verbs::BootstrapConfig::from_environment();
    if (cfg.size != 2) {
      fmt::print(stderr, "ucx_pingpong: needs exactly 2 ranks, got {} (run: tw-run -n 2 ...)\n",
                 cfg.size);
      return 2;
    }
    tw::verbs::Bootstrap boot(cfg);
    const int peer_rank = 1 - cfg.rank;
    const auto peer_of = [&](const std::vector<Blob>& all_blobs) -> const Blob& {
      return all_blobs[static_cast<std::size_t>(peer_rank)];
    };

    const std::vector<std::size_t> sizes = opt.sizes();
    const std::size_t max_size = std::ranges::max(sizes);
    // [0, rx): what we send; [rx, 2 rx): where the peer writes; then the
    // flag word the peer writes and the word we send from.
    const std::size_t rx = (max_size + 4095) / 4096 * 4096;
    const std::size_t flag_at = 2 * rx, word_at = 2 * rx + 64;

    Context ctx;
    Worker worker(ctx.h);
    std::unique_ptr<Endpoint> endpoint;
    if (server.empty()) {
      Blob my_address;
      ucp_address_t* a = nullptr;
      std::size_t n = 0;
      check(ucp_worker_get_address(worker.h, &a, &n), "ucp_worker_get_address");
      my_address = to_blob(a, n);
      ucp_worker_release_address(worker.h, a);
      const auto addresses = boot.allgather(my_address);
      ucp_ep_params_t p{};
      p.field_mask = UCP_EP_PARAM_FIELD_REMOTE_ADDRESS;
      p.address = reinterpret_cast<const ucp_address_t*>(peer_of(addresses).data());
      endpoint = std::make_unique<Endpoint>(worker.h, p);
    } else if (cfg.rank == 0) {
      Listener listener(worker.h, ipv4(server, 0));
      const std::uint16_t port = listener.port();
      (void)boot.allgather(to_blob(&port, sizeof(port)));
      const std::int64_t give_up = tw::now_ns() + std::chrono::nanoseconds(kTimeout).count();
      while (listener.request == nullptr) {
        ucp_worker_progress(worker.h);
        if (tw::now_ns() > give_up)
          throw tw::Error(fmt::format("ucx_pingpong: no connection on {}:{} within {} s", server,
                                      port, kTimeout.count()));
      }
      ucp_ep_params_t p{};
      p.field_mask = UCP_EP_PARAM_FIELD_CONN_REQUEST;
      p.conn_request = listener.request;
      endpoint = std::make_unique<Endpoint>(worker.h, p);
    } else {
      const auto ports = boot.allgather({});
      std::uint16_t port = 0;
      std::memcpy(&port, ports[0].data(), sizeof(port));
      const sockaddr_in to = ipv4(server, port);
      const sockaddr_in from = ipv4(client.empty() ? std::string("0.0.0.0") : client, 0);
      ucp_ep_params_t p{};
      p.field_mask = UCP_EP_PARAM_FIELD_FLAGS | UCP_EP_PARAM_FIELD_SOCK_ADDR;
      p.flags = UCP_EP_PARAMS_FLAGS_CLIENT_SERVER;
      p.sockaddr.addr = reinterpret_cast<const sockaddr*>(&to);
      p.sockaddr.addrlen = sizeof(to);
      if (!client.empty()) {
        p.field_mask |= UCP_EP_PARAM_FIELD_LOCAL_SOCK_ADDR;
        p.local_sockaddr.addr = reinterpret_cast<const sockaddr*>(&from);
        p.local_sockaddr.addrlen = sizeof(from);
      }
      endpoint = std::make_unique<Endpoint>(worker.h, p);
    }
    Endpoint& ep = *endpoint;
    if (!server.empty()) {
      // The connection completes only while both workers progress: finish
      // it here, before the bootstrap's collectives block this thread.
      ucp_request_param_t p{};
      wait_request(worker.h, ucp_ep_flush_nbx(ep.h, &p), "connecting (ucp_ep_flush_nbx)");
    }
    Memory mem(ctx.h, 2 * rx + 128);
    Blob my_key;
    {
      void* packed = nullptr;
      std::size_t n = 0;
      check(ucp_rkey_pack(ctx.h, mem.h, &packed, &n), "ucp_rkey_pack");
      my_key = to_blob(packed, n);
      ucp_rkey_buffer_release(packed);
    }
    const auto keys = boot.allgather(my_key);
    const auto base = reinterpret_cast<std::uint64_t>(mem.base);
    const auto bases = boot.allgather(to_blob(&base, sizeof(base)));
    RemoteKey rkey(ep.h, peer_of(keys));
    Link link{worker.h, ep.h, rkey.h, 0};
    std::memcpy(&link.remote_base, peer_of(bases).data(), sizeof(link.remote_base));
    std::unique_ptr<Beside> tw_side;
    if (!beside.empty()) {
      // As tw-pingpong's -d: a comma-separated pair gives each rank its own.
      if (const auto comma = beside.find(','); comma != std::string::npos)
        beside = cfg.rank == 0 ? beside.substr(0, comma) : beside.substr(comma + 1);
      tw_side = std::make_unique<Beside>(beside, cfg, boot, rx);
    }

    const std::string mine = tw::support::current_binding();
    const auto bindings = boot.allgather(to_blob(mine.data(), mine.size()));
    auto text = [](const Blob& x) {
      return std::string(reinterpret_cast<const char*>(x.data()), x.size());
    };
    const char* tls = std::getenv("UCX_TLS");

    tw::bench::RunInfo info;
    info.program = "ucx_pingpong";
    info.test = tw_side       ? "UCP put and tilewire write latency in one launch, alternating in "
                                "blocks, polling the last byte (half round trip)"
                : bw && touch ? "UCP put bandwidth, window 1, the receiver reads every byte"
                : bw ? "UCP put bandwidth (unidirectional; the receiver does not read the data)"
                     : "UCP put latency, polling the last byte (half round trip)";
    info.transport = "UCX";
    info.device = fmt::format(
        "UCX {} (UCX_TLS={}{})", ucp_get_version_string(), tls != nullptr ? tls : "all",
        server.empty() ? ", worker addresses" : ", connection manager, server " + server);
    info.mtu = "-";
    info.binding = "rank 0: " + text(bindings[0]) + ", rank 1: " + text(bindings[1]);
    if (!bw) info.clock = tw::bench::lap_clock_line();
    if (!bw) info.poll = tw::bench::PollPauses::method();
    if (tw_side) {
      info.device += "; tilewire " + tw_side->device();
      info.columns = "#bytes  side     ";
      for (const int p : tw::bench::PollPauses::kTried)
        info.columns += fmt::format(" {:>10}", fmt::format("{} pause{}", p, p == 1 ? "" : "s"));
      info.columns +=
          fmt::format(" {:>10}   (medians of the blocks' median half round trips, us)", "best");
      info.poll = fmt::format("each count of {} pauses a poll, a block of {} iterations each side",
                              fmt::join(tw::bench::PollPauses::kTried, ", "), Beside::kBlock);
    }
    info.extra = fmt::format("iterations {} (+{} warm-up dropped), {}", iters, warmup,
                             bw ? fmt::format("window {}", touch ? 1 : window)
                                : std::string("spin, progressing the worker"));
    if (tw_side)
      info.extra = fmt::format(
          "iterations {} each side, in cycles of one block at each count (+1 cycle of warm-up "
          "dropped), the order of the sides swapped every cycle; spin, UCX progressing the worker",
          Beside::cycles(iters) * Beside::kBlock * tw::bench::PollPauses::kTried.size());
    const bool report = cfg.rank == 0;
    tw::bench::Json w;
    if (report && json) w = tw::bench::json_report(info);
    if (report && !json) tw::bench::print_header(info, bw);

    std::byte* send = mem.base;
    std::byte* recv = mem.base + rx;
    auto* flag = reinterpret_cast<volatile std::uint64_t*>(mem.base + flag_at);
    auto* word = reinterpret_cast<std::uint64_t*>(mem.base + word_at);
    std::uint64_t flags_sent = 0, flags_seen = 0;
    // A word to the peer's flag, ordered after everything put before it.
    auto signal = [&] {
      link.fence();
      *word = ++flags_sent;
      link.put_now(reinterpret_cast<const std::byte*>(word), sizeof(*word), flag_at);
    };
    auto await_signal = [&] { await<std::uint64_t>(worker.h, flag, ++flags_seen, peer_rank); };

    for (const std::size_t s : sizes) {
      boot.barrier();
      std::vector<double> samples;
      samples.reserve(tw::bench::PollPauses::kTrials * tw::bench::PollPauses::kTrialIterations +
                      iters + warmup);
      if (tw_side) {
        // Each side's stamps count on from its last block, so a block's
        // first look cannot take the byte its last one left.
        const volatile std::byte* last = recv + s - 1;
        std::byte* stamp = send + s - 1;
        tw_side->size(s);
        const auto& counts = tw::bench::PollPauses::kTried;
        BesideRow row;
        row.cycles = Beside::cycles(iters);
        std::array<std::array<std::vector<double>, counts.size()>, 2> blocks;
        for (auto& side : blocks)
          for (auto& v : side)
            v.reserve(row.cycles);  // nothing allocated between the blocks
        std::array<unsigned, 2> sent{};
        samples.reserve(Beside::kBlock + 1);
        for (std::size_t c = 0; c <= row.cycles; ++c) {  // cycle 0: warm-up, dropped
          std::array<double, 2> best{1e300, 1e300};
          for (std::size_t k = 0; k < counts.size(); ++k) {
            for (int o = 0; o < 2; ++o) {
              const int side = c % 2 == 0 ? o : 1 - o;
              const int p = counts[k];
              samples.clear();
              tw::bench::LapClock clock(samples, 2.0);
              for (std::size_t i = 0; i < Beside::kBlock; ++i) {
                const auto want = static_cast<std::byte>(sent[side]++ % 255 + 1);
                if (cfg.rank == 0) (void)clock.lap();
                if (side == 1) {
                  tw_side->round_trip(cfg.rank, want, p);
                } else if (cfg.rank == 0) {
                  *stamp = want;
                  link.put_now(send, s, rx);
                  await<std::byte>(worker.h, last, want, peer_rank, p);
                } else {
                  await<std::byte>(worker.h, last, want, peer_rank, p);
                  *stamp = want;
                  link.put_now(send, s, rx);
                }
              }
              if (cfg.rank != 0 || c == 0) continue;
              (void)clock.lap();
              const double m = tw::bench::median_of(samples);
              blocks[static_cast<std::size_t>(side)][k].push_back(m);
              best[static_cast<std::size_t>(side)] =
                  std::min(best[static_cast<std::size_t>(side)], m);
            }
          }
          if (cfg.rank == 0 && c > 0) row.ratios.push_back(best[1] / best[0]);
        }
        for (std::size_t side = 0; side < 2; ++side)
          for (std::size_t k = 0; k < counts.size(); ++k)
            row.us[side][k] = tw::bench::median_of(blocks[side][k]);
        if (report) tw::bench::emit_beside_row(w, json, s, row);
        continue;
      }
      if (!bw) {
        // ucx_perftest's ucp_put_lat: the last byte carries a stamp.
        const volatile std::byte* last = recv + s - 1;
        std::byte* stamp = send + s - 1;
        // Rank 0's choice of pauses, over the bootstrap (both ranks are
        // between the same two iterations when it runs).
        tw::bench::PollPauses pauses(
            [&](int choice) {
              int theirs = 0;
              std::memcpy(&theirs, boot.allgather(to_blob(&choice, sizeof choice))[0].data(),
                          sizeof theirs);
              return theirs;
            },
            s);
        tw::bench::LapClock clock(samples, 2.0);
        const std::size_t lead = pauses.lead() + warmup;
        for (std::size_t i = 0; i < lead + iters; ++i) {
          const auto want = static_cast<std::byte>(i % 255 + 1);
          if (cfg.rank == 0) {
            const int p = pauses.at(i, clock.lap());
            *stamp = want;
            link.put_now(send, s, rx);
            await<std::byte>(worker.h, last, want, peer_rank, p);
          } else {
            const int p = pauses.at(i);
            await<std::byte>(worker.h, last, want, peer_rank, p);
            *stamp = want;
            link.put_now(send, s, rx);
          }
        }
        if (cfg.rank == 0) clock.lap();
        if (report)
          tw::bench::emit_latency_row(w, json, s, iters, tw::bench::summarize(samples, lead),
                                      pauses.describe());
        continue;
      }
      if (touch) {
        for (std::size_t i = 0; i < iters + warmup; ++i) {
          if (cfg.rank == 0) {
            const std::int64_t t0 = tw::now_ns();
            link.put_now(send, s, rx);
            signal();
            await_signal();
            samples.push_back(static_cast<double>(tw::now_ns() - t0) / 1000.0);
          } else {
            await_signal();
            tw::bench::read_every_byte(recv, s);
            signal();
          }
        }
        if (report) {
          double total_us = 0;
          for (std::size_t i = warmup; i < samples.size(); ++i)
            total_us += samples[i];
          tw::bench::emit_bandwidth_row(w, json, s, iters, total_us / 1e6,
                                        tw::bench::summarize(samples, warmup));
        }
        continue;
      }
      // Plain bandwidth: up to `window` puts in flight, then a flush (every
      // byte has landed) and a flag the peer answers.
      double seconds = 0;
      std::vector<ucs_status_ptr_t> inflight;
      inflight.reserve(static_cast<std::size_t>(window));
      for (int round = 0; round < 2; ++round) {
        const std::size_t n = round == 0 ? std::max<std::size_t>(warmup, 1) : iters;
        samples.clear();
        if (cfg.rank == 0) {
          const std::int64_t t0 = tw::now_ns();
          tw::bench::StreamClock clock(samples, n, t0);
          for (std::size_t i = 0; i < n; ++i) {
            if (inflight.size() == static_cast<std::size_t>(window)) {
              for (auto r : inflight)
                wait_request(worker.h, r, "ucp_put_nbx");
              inflight.clear();
            }
            const ucs_status_ptr_t r = link.put(send, s, rx);
            if (UCS_PTR_IS_ERR(r)) check(UCS_PTR_STATUS(r), "ucp_put_nbx");
            if (r != nullptr) inflight.push_back(r);
            clock.posted(i);
          }
          for (auto r : inflight)
            wait_request(worker.h, r, "ucp_put_nbx");
          inflight.clear();
          link.flush();
          signal();
          await_signal();
          seconds = static_cast<double>(tw::now_ns() - t0) / 1e9;
        } else {
          await_signal();
          signal();
        }
      }
      if (report)
        tw::bench::emit_bandwidth_row(w, json, s, iters, seconds, tw::bench::summarize(samples));
    }
    link.flush();
    boot.barrier();
    if (report && json) fmt::print("{}\n", w.dump());
    if (report && !json) tw::bench::print_footer();
  } catch (const std::exception& e) {
    fmt::print(stderr, "ucx_pingpong: {}\n", e.what());
    return 1;
  }
  return 0;
}
