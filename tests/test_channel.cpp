// Channel: flow control under stress, configuration checks, oversized messages.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::verbs {
namespace {

using tw::testing::RankContext;
using tw::testing::run_ranks;

// Content of word i of message seq (xor keeps it from being a linear induction variable).
std::uint64_t word_of(std::uint64_t seq, std::size_t i) {
  return (seq * 0x9E3779B97F4A7C15ULL) ^ (i * 0xC2B2AE3D27D4EB4FULL);
}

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
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    ChannelHub hub(*ctx.cq);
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
  const char* down = std::getenv("TW_TEST_RAIL_DOWN");
  if (down == nullptr) GTEST_SKIP() << "TW_TEST_RAIL_DOWN unset (the soft-RoCE rails mode sets it)";
  const long messages = tw::testing::scaled(400'000);
  ChannelConfig cfg;
  cfg.slots = 8;
  cfg.slot_bytes = 256;
  cfg.credit_batch = 2;
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    ChannelHub hub(*ctx.cq);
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
          ASSERT_EQ(std::system(down), 0) << down;
          std::printf("rails: '%s' took %.1f ms\n", down, static_cast<double>(now_ns() - t0) / 1e6);
        }
        const std::size_t n = 1 + m % 28;
        for (std::size_t i = 0; i < n; ++i)
          words[i] = word_of(m, i);
        hub.send(tx, static_cast<std::uint32_t>(m % 65536),
                 {reinterpret_cast<std::byte*>(words), n * 8}, deadline);
      }
      EXPECT_EQ(tx.sent(), static_cast<std::uint64_t>(messages));
      ctx.boot.barrier();
      if (const char* up = std::getenv("TW_TEST_RAIL_UP")) {
        EXPECT_EQ(std::system(up), 0) << up;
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

}  // namespace
}  // namespace tw::verbs
