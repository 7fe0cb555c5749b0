// Protocol tests on the in-process loopback transport: channels, the tree
// barrier and the stage engine with every rank a thread of this process, and
// faults injected at chosen messages (late, dropped and corrupted
// completions, a rank killed mid-protocol). Each asserts what the survivors
// see and that no rank hangs.
#include <gtest/gtest.h>

#include <algorithm>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <random>
#include <vector>

#include "thread_ranks.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/testing/loopback.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw {
namespace {

using testing::fresh_job_key;
using testing::run_threads;
using testing::ThreadResult;
using verbs::loopback::Fault;
using verbs::loopback::FaultKind;

constexpr auto kDeadline = std::chrono::seconds(5);

struct LoopRank {
  explicit LoopRank(const verbs::BootstrapConfig& c)
      : boot(c),
        device(verbs::Device::open("loop", verbs::DeviceOptions{c.rank, c.job_key})),
        cq(device->create_completion_queue(4096)) {}
  verbs::Bootstrap boot;
  std::unique_ptr<verbs::Device> device;
  std::unique_ptr<verbs::CompletionQueue> cq;
};

// A ring of 8 slots of 128 bytes with a credit every 2: full within a few
// messages, so the credit path runs all the time.
verbs::ChannelConfig small_ring() {
  verbs::ChannelConfig cfg;
  cfg.slots = 8;
  cfg.slot_bytes = 128;
  cfg.credit_batch = 2;
  return cfg;
}

std::uint64_t word_of(std::uint64_t seq, std::size_t i) {
  return (seq * 0x9E3779B97F4A7C15ULL) ^ (i * 0xC2B2AE3D27D4EB4FULL);
}

// Runs `body`; if it throws, notes in `expired` whether `deadline` had passed
// by then (a survivor must learn of a failure from the failure, not from its
// own deadline), and rethrows.
template <typename F>
void noting_expiry(const Deadline& deadline, char& expired, F&& body) {
  try {
    body();
  } catch (const Error&) {
    expired = deadline.expired() ? 1 : 0;
    throw;
  }
}

// Rank 0 streams `messages` messages of 1..14 words to rank 1 through a small
// ring; rank 1 checks each one. Returns what each rank threw; `expired[r]`
// (when given) says whether rank r's deadline had passed when it failed.
std::vector<ThreadResult> stream(const std::string& job, std::uint64_t messages,
                                 std::uint64_t* received,
                                 std::chrono::milliseconds wait = kDeadline,
                                 std::vector<char>* expired = nullptr) {
  std::vector<char> ignored(2, 0);
  std::vector<char>& passed = expired != nullptr ? *expired : ignored;
  passed.assign(2, 0);
  const verbs::ChannelConfig cfg = small_ring();
  return run_threads(2, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    verbs::Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, verbs::Mesh::all_peers(ctx.boot));
    verbs::Endpoint& ep = mesh.to(1 - c.rank);
    verbs::ChannelHub hub(*ctx.cq);
    const Deadline deadline = Deadline::after(wait);
    noting_expiry(deadline, passed[static_cast<std::size_t>(c.rank)], [&] {
      if (c.rank == 0) {
        verbs::ChannelSender tx(*ctx.device, ep, cfg);
        tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
        hub.attach(tx);
        std::mt19937_64 rng(1);
        std::uint64_t words[14];
        for (std::uint64_t m = 0; m < messages; ++m) {
          const std::size_t n = 1 + rng() % 14;
          for (std::size_t i = 0; i < n; ++i)
            words[i] = word_of(m, i);
          hub.send(tx, static_cast<std::uint32_t>(m), {reinterpret_cast<std::byte*>(words), n * 8},
                   deadline);
        }
        ctx.boot.barrier();  // the last credit lands in memory we still own
      } else {
        verbs::ChannelReceiver rx(*ctx.device, ep, cfg);
        rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
        hub.attach(rx);
        std::mt19937_64 rng(1);
        for (std::uint64_t m = 0; m < messages; ++m) {
          const verbs::Message msg = hub.receive(rx, deadline);
          const std::size_t n = 1 + rng() % 14;
          if (msg.tag != static_cast<std::uint32_t>(m) || msg.payload.size() != n * 8)
            throw Error("message " + std::to_string(m) + " arrived as tag " +
                        std::to_string(msg.tag) + " with " + std::to_string(msg.payload.size()) +
                        " bytes");
          for (std::size_t i = 0; i < n; ++i) {
            std::uint64_t w;
            std::memcpy(&w, msg.payload.data() + i * 8, 8);
            if (w != word_of(m, i)) throw Error("message " + std::to_string(m) + " is damaged");
          }
          if (rx.release() != verbs::Status::ok) throw Error("release failed");
          if (received != nullptr) *received = m + 1;
        }
        ctx.boot.barrier();
      }
    });
  });
}

// Ranks that failed wait here for the others before tearing down: a rank
// that leaves closes its connections, and a survivor still waiting would
// name it instead of the rank that died first.
class FailLatch {
 public:
  explicit FailLatch(int n) : left_(n) {}
  template <typename F>
  void run(F&& body) {
    try {
      body();
    } catch (const Error&) {
      arrive();
      throw;
    }
    arrive();
  }

 private:
  void arrive() {
    std::unique_lock lock(mu_);
    --left_;
    cv_.notify_all();
    cv_.wait_for(lock, kDeadline, [&] { return left_ == 0; });
  }
  std::mutex mu_;
  std::condition_variable cv_;
  int left_;
};

void expect_ok(const std::vector<ThreadResult>& results) {
  for (const ThreadResult& r : results)
    EXPECT_TRUE(r.ok()) << "rank " << r.rank << ": " << r.error;
}

// ---- channels ----------------------------------------------------------------

TEST(Loopback, ChannelStreamsInOrderThroughASmallRing) {
  const std::string job = fresh_job_key();
  std::uint64_t received = 0;
  expect_ok(stream(job, 20000, &received));
  EXPECT_EQ(received, 20000U);
}

// Late completions (1 ms each for 200 messages) delay but do not reorder or
// lose anything: the fabric completes in order, as an RC queue pair does.
TEST(Loopback, LateCompletionsKeepEveryMessageInOrder) {
  const std::string job = fresh_job_key();
  verbs::loopback::inject(job, Fault{FaultKind::delay, 0, 1, 100, 200, 1'000'000});
  std::uint64_t received = 0;
  const auto results = stream(job, 2000, &received);
  const auto st = verbs::loopback::stats(job);
  expect_ok(results);
  EXPECT_EQ(received, 2000U);
  EXPECT_EQ(st.delayed, 200U);
}

// A slot header corrupted in flight is refused, naming the sender; the
// sender, left without credit, learns the receiver is gone: no rank hangs.
TEST(Loopback, ACorruptSlotHeaderIsNamedAndNobodyHangs) {
  const std::string job = fresh_job_key();
  verbs::loopback::inject(job, Fault{FaultKind::corrupt, 0, 1, 37, 1, 0, /*offset*/ 0, 0x5a});
  std::vector<char> expired;
  const auto results = stream(job, 2000, nullptr, kDeadline, &expired);
  const auto st = verbs::loopback::stats(job);
  EXPECT_EQ(st.corrupted, 1U);
  ASSERT_FALSE(results[1].ok()) << "the receiver accepted a corrupted slot";
  EXPECT_NE(results[1].error.find("rank 0"), std::string::npos) << results[1].error;
  EXPECT_NE(results[1].error.find("sequence"), std::string::npos) << results[1].error;
  ASSERT_FALSE(results[0].ok()) << "the sender finished although the receiver died";
  EXPECT_NE(results[0].error.find("rank 1"), std::string::npos) << results[0].error;
  EXPECT_EQ(results[0].error.find("deadline"), std::string::npos)
      << "the sender waited for its deadline instead of seeing the receiver go: "
      << results[0].error;
  for (int r = 0; r < 2; ++r)
    EXPECT_FALSE(expired[static_cast<std::size_t>(r)]) << "rank " << r << " failed by its deadline";
}

// A message whose completion is lost: its data landed, so the receiver reads
// on, one completion behind, and waits for the last message until its
// deadline, which names the sender. The sender, in the final bootstrap
// barrier, learns the receiver gave up.
TEST(Loopback, ALostCompletionEndsAtTheDeadlineNamingThePeer) {
  const std::string job = fresh_job_key();
  verbs::loopback::inject(job, Fault{FaultKind::drop_completion, 0, 1, 5, 1});
  std::uint64_t received = 0;
  std::vector<char> expired;
  const auto results = stream(job, 50, &received, std::chrono::milliseconds(300), &expired);
  EXPECT_EQ(verbs::loopback::stats(job).dropped, 1U);
  EXPECT_EQ(received, 49U);
  ASSERT_FALSE(results[1].ok());
  EXPECT_NE(results[1].error.find("channel from rank 0: deadline passed"), std::string::npos)
      << results[1].error;
  EXPECT_TRUE(expired[1]) << "the receiver's deadline had not passed when it failed";
  ASSERT_FALSE(results[0].ok());
  EXPECT_NE(results[0].error.find("rank 1"), std::string::npos) << results[0].error;
}

// A batch of completions with a failure and good ones after it: the hub
// returns the failure, and still counts and re-posts for every completion
// the batch took from the queue (the data after the failure is not lost).
// Rank 2 is killed (rank 0 gets its loss), then rank 1 sends; rank 0 polls
// once, with the loss first in its queue.
TEST(Loopback, ABatchWithAFailedCompletionStillCountsTheRest) {
  const std::string job = fresh_job_key();
  const verbs::ChannelConfig cfg = small_ring();
  constexpr std::uint32_t kBefore = 3, kAfter = 20;
  const auto results = run_threads(3, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    // A star: ranks 1 and 2 meet only rank 0 (rank 1 must not hear of 2).
    verbs::Mesh mesh(*ctx.device, *ctx.cq, ctx.boot,
                     c.rank == 0 ? std::vector<int>{1, 2} : std::vector<int>{0});
    verbs::ChannelHub hub(*ctx.cq);
    const Deadline deadline = Deadline::after(kDeadline);
    const std::uint64_t word = 42;
    const std::span<const std::byte> payload{reinterpret_cast<const std::byte*>(&word), 8};
    if (c.rank == 0) {
      verbs::ChannelReceiver rx1(*ctx.device, mesh.to(1), cfg);
      verbs::ChannelReceiver rx2(*ctx.device, mesh.to(2), cfg);
      const auto got = ctx.boot.alltoall({{}, rx1.blob(), rx2.blob()});
      rx1.connect(got[1]);
      rx2.connect(got[2]);
      hub.attach(rx1);
      hub.attach(rx2);
      ctx.boot.barrier();  // rank 2 is killed after this one
      ctx.boot.barrier();  // rank 1 sends after this one
      ctx.boot.barrier();  // our queue: rank 2's loss, then rank 1's messages
      EXPECT_EQ(hub.progress(), verbs::Status::peer_lost);
      EXPECT_EQ(hub.error().peer, 2) << describe(hub.error());
      ctx.boot.barrier();  // rank 1 sends more
      for (std::uint32_t m = 0; m < kBefore + kAfter; ++m) {
        const verbs::Message msg = hub.receive(rx1, deadline);
        EXPECT_EQ(msg.tag, m);
        ASSERT_EQ(rx1.release(), verbs::Status::ok);
      }
      ctx.boot.barrier();
    } else {
      verbs::ChannelSender tx(*ctx.device, mesh.to(0), cfg);
      std::vector<verbs::Blob> out(3);
      out[0] = tx.blob();
      tx.connect(ctx.boot.alltoall(out)[0]);
      hub.attach(tx);
      ctx.boot.barrier();
      if (c.rank == 2) verbs::loopback::kill(job, 2);
      ctx.boot.barrier();
      if (c.rank == 1)
        for (std::uint32_t m = 0; m < kBefore; ++m)
          hub.send(tx, m, payload, deadline);
      ctx.boot.barrier();
      ctx.boot.barrier();
      if (c.rank == 1)
        for (std::uint32_t m = kBefore; m < kBefore + kAfter; ++m)
          hub.send(tx, m, payload, deadline);
      ctx.boot.barrier();
    }
  });
  expect_ok(results);
}

// A receive the hub cannot re-post (the endpoint's receive queue full: the
// test fills the place the arrived message freed) is a failure the hub
// returns and names, not one it drops: the next message would find no
// receive and the connection would fail far from its cause.
TEST(Loopback, AReceiveThatCannotBeRepostedIsNamedAtItsCause) {
  const std::string job = fresh_job_key();
  const verbs::ChannelConfig cfg = small_ring();
  const auto results = run_threads(2, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    verbs::Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, verbs::Mesh::all_peers(ctx.boot));
    verbs::Endpoint& ep = mesh.to(1 - c.rank);
    verbs::ChannelHub hub(*ctx.cq);
    const std::uint64_t word = 7;
    if (c.rank == 0) {
      verbs::ChannelSender tx(*ctx.device, ep, cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      hub.send(tx, 1, {reinterpret_cast<const std::byte*>(&word), 8}, Deadline::after(kDeadline));
      ctx.boot.barrier();
    } else {
      verbs::ChannelReceiver rx(*ctx.device, ep, cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      ctx.boot.barrier();  // the message has landed and consumed a receive
      int filled = 0;
      while (ep.post_recv(99, nullptr, 0, 0) == verbs::Status::ok)
        ++filled;
      EXPECT_GE(filled, 1);
      EXPECT_EQ(hub.progress(), verbs::Status::busy);
      const verbs::Completion& e = hub.error();
      EXPECT_EQ(e.opcode, verbs::Opcode::repost);
      EXPECT_EQ(e.peer, 0);
      EXPECT_NE(describe(e).find("re-posting a receive for rank 0 failed: queue full"),
                std::string::npos)
          << describe(e);
    }
    ctx.boot.barrier();
  });
  expect_ok(results);
}

// A receiver that takes messages but stops returning credit (a hung
// consumer, alive): the sender fills the ring, and its deadline names the
// receiver it waits for; the receiver is not reported lost, and nobody hangs.
TEST(Loopback, AReceiverThatStopsReturningCreditIsNamedAtTheSendersDeadline) {
  const std::string job = fresh_job_key();
  const verbs::ChannelConfig cfg = small_ring();
  std::vector<char> expired(2, 0);
  std::uint64_t sent = 0;
  const auto results = run_threads(2, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    verbs::Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, verbs::Mesh::all_peers(ctx.boot));
    verbs::ChannelHub hub(*ctx.cq);
    hub.watch(ctx.boot);
    const Deadline deadline = Deadline::after(std::chrono::milliseconds(300));
    const std::uint64_t word = 7;
    if (c.rank == 0) {
      verbs::ChannelSender tx(*ctx.device, mesh.to(1), cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      noting_expiry(deadline, expired[0], [&] {
        for (;;) {
          hub.send(tx, 0, std::as_bytes(std::span(&word, 1)), deadline);
          ++sent;
        }
      });
    } else {
      verbs::ChannelReceiver rx(*ctx.device, mesh.to(0), cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      for (std::uint32_t i = 0; i < cfg.slots; ++i)
        (void)hub.receive(rx, Deadline::after(kDeadline));  // taken, never released
      // Alive and holding the ring until the sender has given up: the
      // bootstrap barrier ends when the sender's thread has left it.
      try {
        ctx.boot.barrier();
      } catch (const Error&) {
      }
    }
  });
  EXPECT_EQ(sent, cfg.slots) << "the sender wrote past the credit it had";
  ASSERT_FALSE(results[0].ok());
  EXPECT_NE(results[0].error.find("channel to rank 1: deadline passed"), std::string::npos)
      << results[0].error;
  EXPECT_TRUE(expired[0]) << "the sender failed before its deadline: " << results[0].error;
  EXPECT_EQ(results[0].error.find("peer lost"), std::string::npos)
      << "a live receiver was reported lost: " << results[0].error;
  EXPECT_TRUE(results[1].ok()) << results[1].error;
}

// ---- tree barrier -------------------------------------------------------------

struct Record {
  std::int32_t rank;
  std::uint32_t epoch;
  std::uint64_t check;
};

TEST(Loopback, TreeBarrierExchangeGivesEveryRankEveryRecordEachEpoch) {
  for (const int n : {2, 5, 8}) {
    const std::string job = fresh_job_key();
    // Late completions on a spread of messages: arrivals out of step.
    verbs::loopback::inject(job, Fault{FaultKind::delay, -1, -1, 10, 40, 200'000});
    expect_ok(run_threads(n, job, [&](const verbs::BootstrapConfig& c) {
      LoopRank ctx(c);
      barrier::TreeBarrier tb(*ctx.device, ctx.boot, sizeof(Record), 2);
      for (std::uint32_t e = 0; e < 300; ++e) {
        const Record mine{c.rank, e, word_of(e, static_cast<std::size_t>(c.rank))};
        const auto table =
            tb.exchange(std::as_bytes(std::span(&mine, 1)), Deadline::after(kDeadline));
        for (int r = 0; r < n; ++r) {
          Record got;
          std::memcpy(&got, table.data() + static_cast<std::size_t>(r) * sizeof(Record),
                      sizeof(got));
          if (got.rank != r || got.epoch != e ||
              got.check != word_of(e, static_cast<std::size_t>(r)))
            throw Error("epoch " + std::to_string(e) + ": record of rank " + std::to_string(r) +
                        " is wrong");
        }
      }
      ctx.boot.barrier();  // nobody leaves (closing its connections) while others still wait
    }));
    EXPECT_GT(verbs::loopback::stats(job).delayed, 0U) << "n = " << n;
  }
}

// Rank 3 dies as it sends its 20th barrier message: every survivor names
// rank 3 as lost, before its deadline.
TEST(Loopback, ARankKilledInTheBarrierIsNamedByEverySurvivor) {
  const std::string job = fresh_job_key();
  constexpr int kRanks = 6;
  verbs::loopback::inject(job, Fault{FaultKind::kill_sender, 3, -1, 20, 1});
  FailLatch latch(kRanks);
  std::vector<char> expired(kRanks, 0);
  const auto results = run_threads(kRanks, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    barrier::TreeBarrier tb(*ctx.device, ctx.boot, 0, 2);
    const Deadline deadline = Deadline::after(kDeadline);
    latch.run([&] {
      noting_expiry(deadline, expired[static_cast<std::size_t>(c.rank)], [&] {
        for (int e = 0; e < 1000; ++e)
          tb.wait(deadline);
      });
    });
  });
  EXPECT_EQ(verbs::loopback::stats(job).killed, 1U);
  for (const ThreadResult& r : results) {
    EXPECT_FALSE(r.ok()) << "rank " << r.rank << " finished 1000 barriers with rank 3 dead";
    EXPECT_FALSE(expired[static_cast<std::size_t>(r.rank)])
        << "rank " << r.rank << " failed by its deadline";
    if (r.rank == 3) continue;
    EXPECT_NE(r.error.find("rank 3"), std::string::npos) << "rank " << r.rank << ": " << r.error;
    EXPECT_EQ(r.error.find("deadline"), std::string::npos) << "rank " << r.rank << ": " << r.error;
  }
}

// ---- stage engine ---------------------------------------------------------------

// The scene of the stage-engine tests: rank r's image is a 96x64 block at
// (20 r, 10 r) with every channel (r + 1) * 8, so `add` of the overlapping
// ones is exact and easy to predict; a 200x120 VDS in 64x64 tiles (narrow
// edge tiles), 8 rows a packet (several packets per tile).
struct AddScene {
  explicit AddScene(int r) : pixels(96 * 64 * 4, static_cast<std::uint8_t>((r + 1) * 8)) {
    config.op = compositor::Operator::add;
    config.vds_width = 200;
    config.vds_height = 120;
    config.tile_width = config.tile_height = 64;
    config.packet_bytes = 64 * 4 * 8;
    image.width = 96;
    image.height = 64;
    image.color = pixels.data();
    image.x = 20 * r;
    image.y = 10 * r;
    image.layer = r;
  }
  std::vector<std::uint8_t> pixels;
  pipeline::PipelineConfig config;
  pipeline::SourceImage image;
};

TEST(Loopback, StageEngineAddsOverlappingImagesExactly) {
  constexpr int kRanks = 4;
  const std::string job = fresh_job_key();
  std::vector<std::uint8_t> shown;
  expect_ok(run_threads(kRanks, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    AddScene scene(c.rank);
    scene.config.channel_slots = 4;  // credit stalls happen
    pipeline::Pipeline p(*ctx.device, ctx.boot, scene.config);
    for (int frame = 0; frame < 3; ++frame) {
      const pipeline::Framebuffer* fb = p.composite(scene.image, Deadline::after(kDeadline));
      if (c.rank == 0) {
        if (fb == nullptr) throw Error("rank 0 shows the VDS but got no framebuffer");
        shown.assign(reinterpret_cast<const std::uint8_t*>(fb->color.data()),
                     reinterpret_cast<const std::uint8_t*>(fb->color.data()) + fb->color.size());
      }
    }
    ctx.boot.barrier();  // nobody leaves while others still wait for the display barrier
  }));
  ASSERT_EQ(shown.size(), 200U * 120 * 4);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 200; ++x) {
      int want = 0;
      for (int r = 0; r < kRanks; ++r)
        if (x >= 20 * r && x < 20 * r + 96 && y >= 10 * r && y < 10 * r + 64) want += (r + 1) * 8;
      const std::uint8_t got = shown[(static_cast<std::size_t>(y) * 200 + x) * 4];
      ASSERT_EQ(got, std::min(want, 255)) << "pixel (" << x << ", " << y << ")";
    }
}

// A rank that dies in a frame is named by every survivor before its deadline.
TEST(Loopback, ARankKilledInAFrameIsNamedByEverySurvivor) {
  constexpr int kRanks = 4;
  const std::string job = fresh_job_key();
  FailLatch latch(kRanks);
  std::vector<char> expired(kRanks, 0);
  const auto results = run_threads(kRanks, job, [&](const verbs::BootstrapConfig& c) {
    LoopRank ctx(c);
    AddScene scene(c.rank);
    pipeline::Pipeline p(*ctx.device, ctx.boot, scene.config);
    (void)p.composite(scene.image, Deadline::after(kDeadline));  // one good frame
    // Rank 2 dies at the next message it sends (its record, or a packet).
    if (c.rank == 2)
      verbs::loopback::inject(c.job_key, Fault{FaultKind::kill_sender, 2, -1, 0, ~0ULL});
    ctx.boot.barrier();
    const Deadline deadline = Deadline::after(kDeadline);
    latch.run([&] {
      noting_expiry(deadline, expired[static_cast<std::size_t>(c.rank)],
                    [&] { (void)p.composite(scene.image, deadline); });
    });
  });
  for (const ThreadResult& r : results) {
    EXPECT_FALSE(r.ok()) << "rank " << r.rank << " finished the frame with rank 2 dead";
    EXPECT_FALSE(expired[static_cast<std::size_t>(r.rank)])
        << "rank " << r.rank << " failed by its deadline";
    if (r.rank == 2) continue;
    EXPECT_NE(r.error.find("rank 2"), std::string::npos) << "rank " << r.rank << ": " << r.error;
    EXPECT_EQ(r.error.find("deadline"), std::string::npos) << "rank " << r.rank << ": " << r.error;
  }
}

}  // namespace
}  // namespace tw
