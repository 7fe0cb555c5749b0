// Channel: flow control under stress, configuration checks, oversized messages.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/mesh.hpp"
#include "tilewire/verbs/receive_pool.hpp"

namespace tw::verbs {
namespace {

using tw::testing::RankContext;
using tw::testing::run_ranks;

// Content of word i of message seq (xor keeps it from being a linear induction variable).
std::uint64_t word_of(std::uint64_t seq, std::size_t i) {
  return (seq * 0x9E3779B97F4A7C15ULL) ^ (i * 0xC2B2AE3D27D4EB4FULL);
}

// One of two ranks: an endpoint to the other and a hub over its queue.
struct TwoRanks {
  explicit TwoRanks(const BootstrapConfig& c)
      : ctx(c), mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot)), hub(*ctx.cq) {}
  Endpoint& peer() { return mesh.to(1 - ctx.boot.rank()); }
  RankContext ctx;
  Mesh mesh;
  ChannelHub hub;
};

// 10^6 messages through an 8-slot ring with credits every 2 slots and a
// consumer that stalls at random: every message arrives once, in order,
// intact (an overwritten slot would fail the content check).
TEST(Channel, StressSmallRingRandomConsumerDelays) {
  const long messages = tw::testing::scaled(1'000'000);
  ChannelConfig cfg;
  cfg.slots = 8;
  cfg.slot_bytes = 128;
  cfg.credit_batch = 2;
  auto body = [&](const BootstrapConfig& c) {
    TwoRanks two(c);
    RankContext& ctx = two.ctx;
    Endpoint& ep = two.peer();
    ChannelHub& hub = two.hub;
    const Deadline deadline = Deadline::after(std::chrono::seconds(300));
    std::mt19937_64 rng(c.rank + 1);
    if (c.rank == 0) {
      ChannelSender tx(*ctx.device, ep, cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      std::uint64_t words[14];
      long blocked = 0;
      for (std::uint64_t m = 0; m < static_cast<std::uint64_t>(messages); ++m) {
        const std::size_t n = 1 + rng() % 14;
        for (std::size_t i = 0; i < n; ++i)
          words[i] = word_of(m, i);
        if (!tx.has_credit()) ++blocked;
        const auto tag = static_cast<std::uint32_t>(m % 65536);
        hub.send(tx, tag, {reinterpret_cast<std::byte*>(words), n * 8}, deadline);
      }
      EXPECT_EQ(tx.sent(), static_cast<std::uint64_t>(messages));
      EXPECT_GT(blocked, 0) << "the sender never ran out of credit: flow control was not exercised";
      ctx.boot.barrier();  // the receiver's last credit lands in memory we still own
    } else {
      ChannelReceiver rx(*ctx.device, ep, cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      std::uint64_t bad = 0;
      for (long m = 0; m < messages; ++m) {
        const Message msg = hub.receive(rx, deadline);
        ASSERT_EQ(msg.seq, static_cast<std::uint64_t>(m));
        ASSERT_EQ(msg.tag, static_cast<std::uint32_t>(m & 0xffff))
            << "message " << m << " len " << msg.payload.size() << " seq " << msg.seq;
        ASSERT_EQ(msg.payload.size() % 8, 0U);
        for (std::size_t i = 0; i < msg.payload.size() / 8; ++i) {
          std::uint64_t w = 0;
          std::memcpy(&w, msg.payload.data() + i * 8, 8);
          bad += w != word_of(static_cast<std::uint64_t>(m), i);
        }
        // Stall now and then, so the ring fills and the sender must wait.
        if (rng() % 64 == 0) {
          const std::int64_t until = now_ns() + static_cast<std::int64_t>(rng() % 20'000);
          while (now_ns() < until) {
          }
        }
        ASSERT_EQ(rx.release(), Status::ok);
      }
      EXPECT_EQ(bad, 0U);
      EXPECT_FALSE(rx.peek().has_value());
      ctx.boot.barrier();
    }
  };
  tw::testing::expect_all_ok(run_ranks(2, body, {std::chrono::seconds(600), {}}));
}

// Two rails (TW_TEST_TRANSPORT names ibverbs:A+B per rank; the soft-RoCE
// suite's rails mode): the sender takes its connection's rail down a quarter
// of the way through a stream (TW_TEST_RAIL_DOWN, a command) and the stream
// goes on over the other rail, every message once, in order, intact; both
// ends' connections end on the other rail. TW_TEST_RAIL_UP restores it.
TEST(Channel, StreamSurvivesItsRailTakenDown) {
  const std::string down = tw::testing::rail_command("TW_TEST_RAIL_DOWN");
  if (down.empty()) GTEST_SKIP() << "TW_TEST_RAIL_DOWN unset (the soft-RoCE rails mode sets it)";
  const long messages = tw::testing::scaled(400'000);
  ChannelConfig cfg;
  cfg.slots = 8;
  cfg.slot_bytes = 256;
  cfg.credit_batch = 2;
  auto body = [&](const BootstrapConfig& c) {
    TwoRanks two(c);
    RankContext& ctx = two.ctx;
    Endpoint& ep = two.peer();
    ChannelHub& hub = two.hub;
    const Deadline deadline = Deadline::after(std::chrono::seconds(120));
    const int first_rail = ep.rail();
    if (c.rank == 0) {
      ChannelSender tx(*ctx.device, ep, cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      std::uint64_t words[28];
      for (std::uint64_t m = 0; m < static_cast<std::uint64_t>(messages); ++m) {
        if (m == static_cast<std::uint64_t>(messages / 4)) {
          const std::int64_t t0 = now_ns();
          ASSERT_EQ(std::system(down.c_str()), 0) << down;
          std::printf("rails: '%s' took %.1f ms\n", down.c_str(),
                      static_cast<double>(now_ns() - t0) / 1e6);
        }
        const std::size_t n = 1 + m % 28;
        for (std::size_t i = 0; i < n; ++i)
          words[i] = word_of(m, i);
        hub.send(tx, static_cast<std::uint32_t>(m % 65536),
                 {reinterpret_cast<std::byte*>(words), n * 8}, deadline);
      }
      EXPECT_EQ(tx.sent(), static_cast<std::uint64_t>(messages));
      ctx.boot.barrier();
      if (const std::string up = tw::testing::rail_command("TW_TEST_RAIL_UP"); !up.empty()) {
        EXPECT_EQ(std::system(up.c_str()), 0) << up;
      }
    } else {
      ChannelReceiver rx(*ctx.device, ep, cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      std::uint64_t bad = 0;
      std::int64_t longest = 0;  // the longest wait for one message: the move's stall
      for (long m = 0; m < messages; ++m) {
        const std::int64_t t0 = now_ns();
        const Message msg = hub.receive(rx, deadline);
        longest = std::max(longest, now_ns() - t0);
        ASSERT_EQ(msg.seq, static_cast<std::uint64_t>(m));
        ASSERT_EQ(msg.tag, static_cast<std::uint32_t>(m & 0xffff));
        ASSERT_EQ(msg.payload.size(), 8 * (1 + static_cast<std::size_t>(m) % 28));
        for (std::size_t i = 0; i < msg.payload.size() / 8; ++i) {
          std::uint64_t w = 0;
          std::memcpy(&w, msg.payload.data() + i * 8, 8);
          bad += w != word_of(static_cast<std::uint64_t>(m), i);
        }
        ASSERT_EQ(rx.release(), Status::ok);
      }
      EXPECT_EQ(bad, 0U);
      EXPECT_FALSE(rx.peek().has_value());
      std::printf("rails: %ld messages, the longest wait for one %.1f ms\n", messages,
                  static_cast<double>(longest) / 1e6);
      ctx.boot.barrier();
    }
    EXPECT_NE(ep.rail(), first_rail) << "rank " << c.rank << "'s connection stayed on its rail";
    EXPECT_EQ(ctx.device->connections_moved(), 1U);
  };
  tw::testing::expect_all_ok(run_ranks(2, body, {std::chrono::seconds(300), {}}));
}

TEST(Channel, ConfigMustBePowersOfTwo) {
  auto msg = [](ChannelConfig c) {
    try {
      c.validate();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(msg(ChannelConfig{}), "accepted");
  EXPECT_NE(msg(ChannelConfig{12, 4096, 0}).find("slots = 12"), std::string::npos);
  EXPECT_NE(msg(ChannelConfig{16, 5000, 0}).find("slot_bytes = 5000"), std::string::npos);
  EXPECT_NE(msg(ChannelConfig{16, 4096, 32}).find("credit_batch = 32"), std::string::npos);
}

TEST(Channel, MessageLargerThanASlotIsRefused) {
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    ChannelConfig cfg{4, 256, 0};
    ChannelHub hub(*ctx.cq);
    if (c.rank == 0) {
      ChannelSender tx(*ctx.device, mesh.to(1), cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      std::vector<std::byte> big(tx.capacity() + 1);
      EXPECT_EQ(tx.try_send(0, big), Status::too_large);
      EXPECT_EQ(tx.commit(0, tx.capacity() + 1), Status::too_large);
      try {
        hub.send(tx, 0, big, Deadline::after(std::chrono::seconds(5)));
        ADD_FAILURE() << "oversized message accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("larger than a slot"), std::string::npos) << e.what();
      }
      EXPECT_EQ(tx.sent(), 0U);
    } else {
      ChannelReceiver rx(*ctx.device, mesh.to(0), cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// A pooled channel over many epochs, as the pipeline's frames use it: each
// epoch the receiver grants a different run of its pool (sizes 1 to 8,
// anywhere in it, the pool growing to a new region half way) for a
// different number of messages, some epochs none; the sender has no credit
// before the epoch's grant, learns the count and tag from it, writes every
// message once, in order, intact (a slot written outside the run, or a
// stale run, fails the content check), and has no credit once the count is
// sent. A grant over unconsumed messages, or larger than both ends keep in
// flight, is refused naming the rank.
TEST(Channel, PooledGrantsAcrossEpochs) {
  constexpr std::uint32_t kEpochs = 40;
  ChannelConfig cfg;
  cfg.slots = 8;
  cfg.slot_bytes = 128;
  // What both ends know of epoch e (the pipeline: from the routes).
  const auto messages_of = [](std::uint32_t e) { return e % 5 == 3 ? 0U : 1 + (e * 37U) % 60; };
  const auto slots_of = [](std::uint32_t e, std::uint32_t m) {
    return m == 0 ? 0U : std::min(8U >> (e % 4), std::bit_ceil(m));
  };
  auto body = [&](const BootstrapConfig& c) {
    TwoRanks two(c);
    RankContext& ctx = two.ctx;
    Endpoint& ep = two.peer();
    ChannelHub& hub = two.hub;
    const Deadline deadline = Deadline::after(std::chrono::seconds(120));
    std::uint64_t words[14];
    if (c.rank == 0) {
      ChannelSender tx(*ctx.device, ep, cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      EXPECT_TRUE(tx.pooled());
      std::uint64_t seq = 0;
      for (std::uint32_t e = 0; e < kEpochs; ++e) {
        tx.begin_epoch(e);
        EXPECT_FALSE(tx.has_credit()) << "epoch " << e << ": credit before its grant";
        ctx.boot.barrier();  // the receiver grants after this
        while (!tx.granted()) {
          ASSERT_EQ(hub.progress(), Status::ok);
          if (tx.granted()) break;
          ASSERT_NE(hub.wait(deadline), Status::timeout) << "epoch " << e << ": no grant";
        }
        ASSERT_FALSE(tx.refused_grant());
        EXPECT_EQ(tx.granted_messages(), messages_of(e));
        EXPECT_EQ(tx.grant_tag(), e * 7 + 1);
        for (std::uint32_t m = 0; m < messages_of(e); ++m, ++seq) {
          const std::size_t n = 1 + seq % 7;
          for (std::size_t i = 0; i < n; ++i)
            words[i] = word_of(seq, i);
          hub.send(tx, e, {reinterpret_cast<std::byte*>(words), n * 8}, deadline);
        }
        EXPECT_FALSE(tx.has_credit()) << "epoch " << e << ": credit beyond the grant's count";
        ctx.boot.barrier();  // the epoch's end (the pipeline's display barrier)
      }
      // One message under a last grant, left unconsumed.
      tx.begin_epoch(kEpochs);
      ctx.boot.barrier();
      while (!tx.granted())
        ASSERT_NE(hub.wait(deadline), Status::timeout);
      hub.send(tx, 0, {reinterpret_cast<std::byte*>(words), 8}, deadline);
      ctx.boot.barrier();
    } else {
      ReceivePool pool(*ctx.device, cfg.slot_bytes, 64 * cfg.slot_bytes);
      ChannelReceiver rx(*ctx.device, ep, cfg, pool);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      EXPECT_EQ(rx.grant_cap(), 8U);
      std::uint64_t seq = 0, bad = 0;
      for (std::uint32_t e = 0; e < kEpochs; ++e) {
        rx.revoke();
        pool.reserve(e < kEpochs / 2 ? 16 : 48);  // a new region half way
        const std::uint32_t m = messages_of(e), count = slots_of(e, m);
        const std::uint32_t first = count == 0 ? 0 : (e * 5) % (pool.capacity() - count + 1);
        ctx.boot.barrier();
        rx.grant(e, first, count, m, e * 7 + 1);
        for (std::uint32_t k = 0; k < m; ++k, ++seq) {
          const Message msg = hub.receive(rx, deadline);
          ASSERT_EQ(msg.seq, seq);
          ASSERT_EQ(msg.tag, e);
          ASSERT_EQ(msg.payload.size(), 8 * (1 + seq % 7));
          for (std::size_t i = 0; i < msg.payload.size() / 8; ++i) {
            std::uint64_t w = 0;
            std::memcpy(&w, msg.payload.data() + i * 8, 8);
            bad += w != word_of(seq, i);
          }
          ASSERT_EQ(rx.release(), Status::ok);
        }
        EXPECT_FALSE(rx.peek().has_value());
        ctx.boot.barrier();
      }
      EXPECT_EQ(bad, 0U);
      EXPECT_GE(pool.capacity(), 48U);
      rx.revoke();
      ctx.boot.barrier();
      rx.grant(kEpochs, 0, 1, 1, 0);
      (void)hub.receive(rx, deadline);  // arrived, not released
      const auto refusal = [&](std::uint32_t count, std::uint32_t messages) {
        try {
          rx.grant(kEpochs + 1, 0, count, messages, 0);
        } catch (const Error& e) {
          return std::string(e.what());
        }
        return std::string("granted");
      };
      const std::string unconsumed = refusal(1, 1);
      EXPECT_NE(unconsumed.find("rank 0"), std::string::npos) << unconsumed;
      EXPECT_NE(unconsumed.find("unconsumed"), std::string::npos) << unconsumed;
      ASSERT_EQ(rx.release(), Status::ok);
      const std::string too_many = refusal(16, 16);
      EXPECT_NE(too_many.find("at most 8"), std::string::npos) << too_many;
      ctx.boot.barrier();
    }
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// A frame's grants fit the pool's budget by halving the largest wishes
// first; more senders than the budget's slots is named.
TEST(ReceivePool, FitHalvesTheLargestWishesFirst) {
  std::vector<std::uint32_t> wishes{8, 8, 8};
  EXPECT_EQ(ReceivePool::fit(wishes, 10), 10U);
  EXPECT_EQ(wishes, (std::vector<std::uint32_t>{2, 4, 4}));
  wishes = {16, 1, 2};
  EXPECT_EQ(ReceivePool::fit(wishes, 8), 7U);
  EXPECT_EQ(wishes, (std::vector<std::uint32_t>{4, 1, 2}));
  wishes = {4, 2};
  EXPECT_EQ(ReceivePool::fit(wishes, 64), 6U);  // room: untouched
  EXPECT_EQ(wishes, (std::vector<std::uint32_t>{4, 2}));
  wishes = {1, 1, 1};
  try {
    (void)ReceivePool::fit(wishes, 2);
    ADD_FAILURE() << "three senders fitted into two slots";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("TW_RING_BUDGET"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tw::verbs
