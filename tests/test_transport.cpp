// Transport tests with real processes, on the backend TW_TEST_TRANSPORT names
// (shm on the host, ibverbs:rxeN in the soft-RoCE guest): writes of every
// size at unaligned offsets, the immediate-after-data promise, send/recv,
// range and key checks, a full mesh under oversubscription, a killed peer.
#include <gtest/gtest.h>

#include <csignal>
#include <cstring>
#include <random>
#include <vector>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace tw::verbs {
namespace {

using tw::testing::RankContext;
using tw::testing::run_ranks;
using tw::testing::wait_one;

std::byte pattern(std::size_t i, std::size_t seed) {
  return static_cast<std::byte>((i * 131 + seed * 7 + (i >> 8)) & 0xff);
}

Blob remote_blob(const MemoryRegion& mr) {
  const auto b = mr.remote().to_bytes();
  return Blob(b.begin(), b.end());
}

// Every size of shm's inline small copies (up to 32 bytes) and past them,
// each checked in full and for a byte written beside it.
TEST(Transport, WritesOfEverySizeAtUnalignedOffsets) {
  // clang-format off
  const std::vector<std::size_t> sizes = {0, 1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 24, 31, 32, 33,
                                          63, 64, 65, 4096, (1U << 20) + 3, (8U << 20) + 1};
  // clang-format on
  constexpr std::size_t kSrcOff = 3, kDstOff = 5;
  constexpr auto kGuard = std::byte{0xee};
  const std::size_t span = (8U << 20) + 64;
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(span);
    // The bytes just before and after where the next write lands.
    auto guard = [&](std::size_t n) {
      mr->data()[kDstOff - 1] = kGuard;
      mr->data()[kDstOff + n] = kGuard;
    };
    // Receives are posted before the peer can learn where to write.
    if (c.rank == 1) {
      guard(sizes[0]);
      ASSERT_EQ(ep.post_recv(7, nullptr, 0, 0), Status::ok);
    }
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    const RemoteBuffer peer = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - c.rank)]);
    for (std::size_t k = 0; k < sizes.size(); ++k) {
      const std::size_t n = sizes[k];
      if (c.rank == 0) {
        for (std::size_t i = 0; i < n; ++i)
          mr->data()[kSrcOff + i] = pattern(i, k);
        ASSERT_EQ(ep.write_with_imm(100 + k, *mr, kSrcOff, n, peer, kDstOff,
                                    static_cast<std::uint32_t>(k)),
                  Status::ok);
        const Completion done = wait_one(*ctx.cq);
        ASSERT_TRUE(done.ok()) << describe(done);
        EXPECT_EQ(done.wr_id, 100 + k);
        EXPECT_EQ(done.peer, 1);
      } else {
        const Completion got = wait_one(*ctx.cq);
        ASSERT_TRUE(got.ok()) << describe(got);
        EXPECT_EQ(got.opcode, Opcode::recv_rdma_with_imm);
        ASSERT_TRUE(got.has_imm);
        EXPECT_EQ(got.imm, k);
        // A write longer than one message is split; byte_len counts the last piece.
        const std::size_t max = ctx.device->limits().max_message;
        EXPECT_EQ(got.byte_len, n <= max ? n : (n - 1) % max + 1);
        EXPECT_EQ(got.peer, 0);
        std::size_t bad = 0;
        for (std::size_t i = 0; i < n; ++i)
          bad += mr->data()[kDstOff + i] != pattern(i, k) ? 1 : 0;
        EXPECT_EQ(bad, 0U) << "size " << n;
        EXPECT_EQ(mr->data()[kDstOff - 1], kGuard) << "a byte before a write of " << n;
        EXPECT_EQ(mr->data()[kDstOff + n], kGuard) << "the byte after a write of " << n;
        if (k + 1 < sizes.size()) guard(sizes[k + 1]);
        EXPECT_EQ(ep.post_recv(7, nullptr, 0, 0), Status::ok);
      }
      ctx.boot.barrier();  // the next size overwrites the same bytes
    }
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// The receiver checks every message in full the moment its immediate
// arrives: a payload still in flight would show as a mismatch.
TEST(Transport, ImmediateIsNeverSeenBeforeItsData) {
  const long messages = tw::testing::scaled(20000);
  constexpr std::size_t kSlots = 16, kSlotBytes = 8192, kAckEvery = 4;
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot), EndpointOptions{256, 256});
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(kSlots * kSlotBytes);
    auto ack = ctx.device->allocate(64);
    // Receives first: the peer may write the moment it has our address.
    for (std::size_t i = 0; i < (c.rank == 0 ? 8 : kSlots); ++i) {
      ASSERT_EQ(c.rank == 0 ? ep.post_recv(1, ack.get(), 0, 8) : ep.post_recv(2, nullptr, 0, 0),
                Status::ok);
    }
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    const RemoteBuffer peer = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - c.rank)]);
    std::mt19937 rng(42);
    if (c.rank == 0) {
      long acked = 0;
      for (long m = 0; m < messages; ++m) {
        while (m - acked * static_cast<long>(kAckEvery) >= static_cast<long>(kSlots)) {
          const Completion a = wait_one(*ctx.cq);
          ASSERT_TRUE(a.ok()) << describe(a);
          if (a.opcode == Opcode::recv) {
            ++acked;
            ASSERT_EQ(ep.post_recv(1, ack.get(), 0, 8), Status::ok);
          }
        }
        const std::size_t slot = static_cast<std::size_t>(m) % kSlots;
        const std::size_t len = 8 + rng() % (kSlotBytes - 8);
        std::byte* p = mr->data() + slot * kSlotBytes;
        for (std::size_t i = 0; i < len; ++i)
          p[i] = pattern(i, static_cast<std::size_t>(m));
        ASSERT_EQ(ep.write_with_imm(0, *mr, slot * kSlotBytes, len, peer, slot * kSlotBytes,
                                    static_cast<std::uint32_t>(m), false),
                  Status::ok);
      }
    } else {
      std::uint64_t mismatches = 0;
      for (long m = 0; m < messages; ++m) {
        Completion got = wait_one(*ctx.cq);
        while (got.opcode == Opcode::send)
          got = wait_one(*ctx.cq);  // our acks' completions
        ASSERT_TRUE(got.ok()) << describe(got);
        ASSERT_EQ(got.imm, static_cast<std::uint32_t>(m));
        const std::byte* p = mr->data() + (static_cast<std::size_t>(m) % kSlots) * kSlotBytes;
        for (std::size_t i = 0; i < got.byte_len; ++i)
          mismatches += p[i] != pattern(i, static_cast<std::size_t>(m));
        ASSERT_EQ(ep.post_recv(2, nullptr, 0, 0), Status::ok);
        if ((m + 1) % static_cast<long>(kAckEvery) == 0) {
          ASSERT_EQ(ep.send(3, *ack, 0, 8, true), Status::ok);
        }
      }
      EXPECT_EQ(mismatches, 0U);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// The sleep handshake (armed flag, eventfd; on shm an asymmetric fence):
// with no spinning and no yielding every wait goes to sleep at once, and the
// peer's message must wake it, ping after ping, with the sender's timing
// jittered around the moment the receiver arms. A lost wake-up shows as a
// wait that reaches its deadline.
TEST(Transport, SleepingWaiterIsWokenByEveryMessage) {
  const long rounds = tw::testing::scaled(3000);
  auto body = [&](const BootstrapConfig& c) {
    ::setenv("TW_SPIN_NS", "0", 1);  // this forked rank only
    ::setenv("TW_YIELD_NS", "0", 1);
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot), EndpointOptions{64, 64});
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(64);
    for (int i = 0; i < 16; ++i)
      ASSERT_EQ(ep.post_recv(0, nullptr, 0, 0), Status::ok);
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    const RemoteBuffer peer = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - c.rank)]);
    ctx.boot.barrier();
    std::mt19937 rng(static_cast<unsigned>(c.rank) + 7);
    for (long r = 0; r < rounds; ++r) {
      const bool sends_first = (r % 2 == 0) == (c.rank == 0);
      if (sends_first) {
        const std::int64_t until = now_ns() + static_cast<std::int64_t>(rng() % 20000);
        while (now_ns() < until) {
        }
        ASSERT_EQ(ep.write_with_imm(0, *mr, 0, 0, peer, 0, static_cast<std::uint32_t>(r), false),
                  Status::ok);
      } else {
        const Completion got = wait_one(*ctx.cq, std::chrono::seconds(10));
        ASSERT_TRUE(got.ok()) << describe(got);
        ASSERT_EQ(got.imm, static_cast<std::uint32_t>(r)) << "round " << r;
        ASSERT_EQ(ep.post_recv(0, nullptr, 0, 0), Status::ok);
      }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

TEST(Transport, SendLandsInThePostedReceive) {
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(1 << 16);
    if (c.rank == 1) {
      ASSERT_EQ(ep.post_recv(11, mr.get(), 100, 5000), Status::ok);
      ASSERT_EQ(ep.post_recv(12, mr.get(), 8192, 16), Status::ok);
    }
    ctx.boot.barrier();
    if (c.rank == 0) {
      for (int i = 0; i < 5000; ++i)
        mr->data()[i] = pattern(static_cast<std::size_t>(i), 9);
      ASSERT_EQ(ep.send(1, *mr, 0, 4999), Status::ok);
      ASSERT_EQ(ep.send(2, *mr, 0, 0), Status::ok);
      for (int i = 0; i < 2; ++i)
        ASSERT_TRUE(wait_one(*ctx.cq).ok());
    } else {
      const Completion a = wait_one(*ctx.cq);
      ASSERT_TRUE(a.ok()) << describe(a);
      EXPECT_EQ(a.opcode, Opcode::recv);
      EXPECT_EQ(a.wr_id, 11U);
      EXPECT_EQ(a.byte_len, 4999U);
      for (int i = 0; i < 4999; ++i)
        ASSERT_EQ(mr->data()[100 + i], pattern(static_cast<std::size_t>(i), 9)) << i;
      const Completion b = wait_one(*ctx.cq);
      EXPECT_EQ(b.wr_id, 12U);
      EXPECT_EQ(b.byte_len, 0U);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

TEST(Transport, OutOfRangeAndBadKeysAreRefused) {
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(4096);
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    const RemoteBuffer peer = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - c.rank)]);
    if (c.rank == 0) {
      // Refused locally, before anything is posted.
      EXPECT_EQ(ep.write(1, *mr, 0, 4096, peer, 1), Status::out_of_range);
      EXPECT_EQ(ep.write(1, *mr, 0, 1, peer, 4096), Status::out_of_range);
      EXPECT_EQ(ep.write(1, *mr, 4000, 100, peer, 0), Status::out_of_range);
      EXPECT_EQ(ep.write(1, *mr, 0, 16, peer, ~std::uint64_t{0} - 8), Status::out_of_range);
      // A key the peer never handed out.
      RemoteBuffer forged = peer;
      forged.rkey ^= 0x5a5a00;
      forged.rail_rkey ^= 0x5a5a00;  // and its key on a second rail (ibverbs:A+B)
      const Status st = ep.write(2, *mr, 0, 16, forged, 0);
      if (ctx.device->transport() == Transport::shm) {
        EXPECT_EQ(st, Status::bad_key);
      } else {
        // rdma-core posts it; the peer's NIC refuses and the completion names the peer.
        ASSERT_EQ(st, Status::ok);
        const Completion e = wait_one(*ctx.cq);
        EXPECT_EQ(e.status, Status::bad_key) << describe(e);
        EXPECT_EQ(e.peer, 1);
        EXPECT_NE(describe(e).find("rank 1"), std::string::npos) << describe(e);
      }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// Device::allocate_local: page aligned, zeroed, a source of writes like any
// region (rank 1 writes from it into rank 0 with an immediate, rank 0 sees
// every byte); and on ibverbs no write target: registered without remote
// access, so a peer that writes to it with its key fails (a bad key, on the
// writer's side, naming the rank). shm and loop make no such promise (a
// peer maps the arena whole: docs/SECURITY.md).
TEST(Transport, LocalMemoryIsAWriteSourceAndOnIbverbsNoTarget) {
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    constexpr std::size_t kBytes = 8192;
    auto target = ctx.device->allocate(kBytes);
    auto local = ctx.device->allocate_local(kBytes);
    ASSERT_EQ(reinterpret_cast<std::uintptr_t>(local->data()) % 4096, 0U);
    for (std::size_t i = 0; i < kBytes; ++i)
      ASSERT_EQ(local->data()[i], std::byte{0}) << "byte " << i;
    Blob mine = remote_blob(*target);
    const Blob l = remote_blob(*local);
    mine.insert(mine.end(), l.begin(), l.end());
    const auto blobs = ctx.boot.allgather(mine);
    const Blob& theirs = blobs[static_cast<std::size_t>(1 - c.rank)];
    const std::size_t half = theirs.size() / 2;
    const RemoteBuffer peer_target = RemoteBuffer::from_bytes(std::span(theirs.data(), half));
    const RemoteBuffer peer_local = RemoteBuffer::from_bytes(std::span(theirs.data() + half, half));
    if (c.rank == 0) {
      ASSERT_EQ(ep.post_recv(7, nullptr, 0, 0), Status::ok);
      ctx.boot.barrier();  // the receive is posted
      const Completion got = wait_one(*ctx.cq);
      ASSERT_EQ(got.status, Status::ok) << describe(got);
      for (std::size_t i = 0; i < kBytes; ++i)
        ASSERT_EQ(target->data()[i], pattern(i, 5)) << "byte " << i;
      if (ctx.device->transport() == Transport::ibverbs) {
        ASSERT_EQ(ep.write(9, *target, 0, 64, peer_local, 0), Status::ok);
        const Completion e = wait_one(*ctx.cq);
        EXPECT_EQ(e.status, Status::bad_key) << describe(e);
        EXPECT_EQ(e.peer, 1);
      }
    } else {
      for (std::size_t i = 0; i < kBytes; ++i)
        local->data()[i] = pattern(i, 5);
      ctx.boot.barrier();
      ASSERT_EQ(ep.write_with_imm(3, *local, 0, kBytes, peer_target, 0, 42), Status::ok);
      const Completion done = wait_one(*ctx.cq);
      EXPECT_EQ(done.status, Status::ok) << describe(done);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

// Every rank writes a record into every other rank's memory; 8 ranks on 2
// cores only finish in reasonable time when waits block instead of spinning.
TEST(Transport, FullMeshOfEightUnderOversubscription) {
  constexpr int kRanks = 8;
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    auto mr = ctx.device->allocate(64 * kRanks);
    auto src = ctx.device->allocate(64);
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    for (int p : mesh.peers())
      ASSERT_EQ(mesh.to(p).post_recv(0, nullptr, 0, 0), Status::ok);
    ctx.boot.barrier();
    for (int i = 0; i < 64; ++i)
      src->data()[i] = static_cast<std::byte>(c.rank * 16 + i % 16);
    for (int p : mesh.peers()) {
      const RemoteBuffer rb = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(p)]);
      ASSERT_EQ(
          mesh.to(p).write_with_imm(0, *src, 0, 64, rb, static_cast<std::uint64_t>(c.rank) * 64,
                                    static_cast<std::uint32_t>(c.rank), false),
          Status::ok);
    }
    std::vector<bool> seen(kRanks, false);
    for (int got = 0; got < kRanks - 1;) {
      const Completion x = wait_one(*ctx.cq, std::chrono::seconds(60));
      ASSERT_TRUE(x.ok()) << describe(x);
      if (x.opcode != Opcode::recv_rdma_with_imm) continue;
      ASSERT_EQ(x.imm, static_cast<std::uint32_t>(x.peer));
      seen[static_cast<std::size_t>(x.peer)] = true;
      for (int i = 0; i < 64; ++i) {
        ASSERT_EQ(mr->data()[x.peer * 64 + i], static_cast<std::byte>(x.peer * 16 + i % 16));
      }
      ++got;
    }
    for (int p : mesh.peers())
      EXPECT_TRUE(seen[static_cast<std::size_t>(p)]) << "nothing from rank " << p;
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(kRanks, body));
}

// A process whose device carries another job's key (the bootstrap is the
// same job's, so the addresses do arrive): shm refuses to connect it, on
// both sides, naming the key. (shm only: ibverbs has no job key on the wire.)
TEST(ShmJob, AProcessOfAnotherJobIsRefusedAtTheHandshake) {
  auto body = [&](const BootstrapConfig& c) {
    Bootstrap boot(c);
    auto device =
        Device::open("shm", DeviceOptions{c.rank, c.rank == 1 ? "another-job" : c.job_key});
    auto cq = device->create_completion_queue(64);
    try {
      Mesh mesh(*device, *cq, boot, Mesh::all_peers(boot));
      ADD_FAILURE() << "rank " << c.rank << " connected to another job's process";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("another job (TW_JOB_KEY differs)"), std::string::npos)
          << e.what();
    }
  };
  const auto results = run_ranks(2, body);
  for (const auto& r : results)
    EXPECT_TRUE(r.ok()) << r.describe();
}

// kill -9 of the receiver mid-stream: the sender gets an error naming it
// within its deadline instead of hanging.
// Two rails (the soft-RoCE suite's rails mode): the connection's rail goes
// down with a full window of writes posted and none completed, so the log
// to redo on the other rail is full (send_depth requests) and the count
// note goes ahead of it. Every write must land once, in order, over the
// other rail; the move must not be refused for want of room.
TEST(Transport, AFullLogMovesToTheOtherRail) {
  const std::string down = tw::testing::rail_command("TW_TEST_RAIL_DOWN");
  if (down.empty()) GTEST_SKIP() << "TW_TEST_RAIL_DOWN unset (the soft-RoCE rails mode sets it)";
  constexpr std::uint32_t kDepth = 16;
  constexpr std::size_t kBytes = 256;
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot),
              EndpointOptions{kDepth, 4 * kDepth});
    Endpoint& ep = mesh.to(1 - c.rank);
    auto mr = ctx.device->allocate(kDepth * kBytes);
    if (c.rank == 1) {
      for (std::uint32_t i = 0; i < 2 * kDepth; ++i)
        ASSERT_EQ(ep.post_recv(2, nullptr, 0, 0), Status::ok);
    }
    const auto blobs = ctx.boot.allgather(remote_blob(*mr));
    const RemoteBuffer peer = RemoteBuffer::from_bytes(blobs[static_cast<std::size_t>(1 - c.rank)]);
    if (c.rank == 0) {
      const int first_rail = ep.rail();
      for (std::size_t i = 0; i < kDepth * kBytes; ++i)
        mr->data()[i] = pattern(i, 5);
      ASSERT_EQ(std::system(down.c_str()), 0) << down;
      // Posted before this rank hears of the rail's loss: all taken, none
      // completes on the dead wire.
      for (std::uint32_t m = 0; m < kDepth; ++m)
        ASSERT_EQ(
            ep.write_with_imm(m, *mr, m * kBytes, kBytes, peer, m * kBytes, m, m + 1 == kDepth),
            Status::ok)
            << "write " << m;
      // The move happens as completions are handled; the last write's
      // completion (the one asked for) arrives over the other rail.
      const Deadline deadline = Deadline::after(std::chrono::seconds(60));
      bool done = false;
      while (!done) {
        Completion got[8];
        const int n = ctx.cq->wait(got, deadline);
        ASSERT_GT(n, 0) << "no completion within the deadline after the rail went down";
        for (int i = 0; i < n; ++i) {
          ASSERT_TRUE(got[i].ok()) << describe(got[i]);
          done = done || got[i].opcode == Opcode::write ||  // ibverbs: a write_with_imm's
                 got[i].opcode == Opcode::write_with_imm;   // completion says write
        }
      }
      EXPECT_NE(ep.rail(), first_rail);
      EXPECT_EQ(ctx.device->connections_moved(), 1U);
    } else {
      std::uint64_t mismatches = 0;
      for (std::uint32_t m = 0; m < kDepth; ++m) {
        const Completion got = wait_one(*ctx.cq, std::chrono::seconds(60));
        ASSERT_TRUE(got.ok()) << describe(got);
        ASSERT_EQ(got.imm, m);
        for (std::size_t i = 0; i < kBytes; ++i)
          mismatches += mr->data()[m * kBytes + i] != pattern(m * kBytes + i, 5);
      }
      EXPECT_EQ(mismatches, 0U);
    }
    ctx.boot.barrier();
    if (const std::string up = tw::testing::rail_command("TW_TEST_RAIL_UP");
        !up.empty() && c.rank == 0) {
      EXPECT_EQ(std::system(up.c_str()), 0) << up;
    }
  };
  tw::testing::expect_all_ok(run_ranks(2, body, {std::chrono::seconds(180), {}}));
}

TEST(Transport, KilledPeerIsNamedWithinTheDeadline) {
  auto body = [&](const BootstrapConfig& c) {
    RankContext ctx(c);
    Mesh mesh(*ctx.device, *ctx.cq, ctx.boot, Mesh::all_peers(ctx.boot));
    Endpoint& ep = mesh.to(1 - c.rank);
    ChannelConfig cfg;
    cfg.slots = 8;
    cfg.slot_bytes = 1024;
    ChannelHub hub(*ctx.cq);
    hub.watch(ctx.boot);  // the job's liveness: rxe reports nothing for a killed peer
    std::vector<std::byte> payload(512, std::byte{1});
    if (c.rank == 0) {
      ChannelSender tx(*ctx.device, ep, cfg);
      tx.connect(ctx.boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      const Deadline deadline = Deadline::after(std::chrono::seconds(20));
      try {
        for (int i = 0; i < 1'000'000; ++i)
          hub.send(tx, 0, payload, deadline);
        ADD_FAILURE() << "a million sends to a dead peer succeeded";
      } catch (const Error& e) {
        // Named as lost (the transport's error or the liveness), not at the deadline.
        EXPECT_NE(std::string(e.what()).find("rank 1"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("peer lost"), std::string::npos) << e.what();
        EXPECT_FALSE(deadline.expired()) << e.what();
      }
    } else {
      ChannelReceiver rx(*ctx.device, ep, cfg);
      rx.connect(ctx.boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      for (int i = 0; i < 100; ++i) {
        hub.receive(rx, Deadline::after(std::chrono::seconds(20)));
        ASSERT_EQ(rx.release(), Status::ok);
      }
      std::raise(SIGKILL);
    }
  };
  const auto results = run_ranks(2, body);
  EXPECT_TRUE(results[0].ok()) << results[0].describe();
  EXPECT_EQ(results[1].signal, SIGKILL) << results[1].describe();
}

}  // namespace
}  // namespace tw::verbs
