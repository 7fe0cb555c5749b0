// Barriers with real processes: N = 1..16, 10,000 consecutive epochs with
// random per-rank delays; no rank leaves before every rank has arrived
// (checked through a shared arrival board, not assumed); every table is
// correct every epoch; odd N, N = 1, k > N; a killed rank is named.
#include <gtest/gtest.h>
#include <sys/mman.h>

#include <atomic>
#include <csignal>
#include <cstring>
#include <random>
#include <string>
#include <thread>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/barrier/dissemination_barrier.hpp"
#include "tilewire/barrier/exchange.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/routing/routing_record.hpp"

namespace tw::barrier {
namespace {

using routing::RoutingRecord;
using tw::testing::run_ranks;

// Arrival board shared by the forked ranks (created before the fork).
struct Board {
  std::atomic<std::uint64_t> arrived[16];
};
Board* make_board() {
  void* p = mmap(nullptr, sizeof(Board), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  return new (p) Board{};
}

RoutingRecord record_of(int rank, std::uint64_t epoch) {
  RoutingRecord r;
  r.rank = rank;
  r.x = rank * 100 + static_cast<int>(epoch % 7);
  r.y = -rank;
  r.width = 640 + static_cast<std::uint32_t>(rank);
  r.height = 480;
  r.layer = static_cast<int>(epoch % 1000) - rank;
  r.frame = static_cast<std::uint32_t>(epoch);
  return r;
}

void delay(std::mt19937& rng) {
  const std::int64_t until = now_ns() + static_cast<std::int64_t>(rng() % 4000);
  while (now_ns() < until) {
  }
}

// `epochs` exchanges of every rank's record on barrier `b`, with random
// per-rank delays; counts the ranks seen leaving early (per the shared
// board) and the wrong records, and expects both to be zero.
template <class Barrier>
void check_exchanges(Barrier& b, int rank, int n, long epochs, Board* board, unsigned seed,
                     const std::string& what) {
  std::mt19937 rng(seed);
  long early = 0, wrong = 0;
  for (long e = 0; e < epochs; ++e) {
    if (rng() % 4 == 0) delay(rng);
    board->arrived[rank].store(static_cast<std::uint64_t>(e + 1), std::memory_order_release);
    const RoutingRecord mine = record_of(rank, static_cast<std::uint64_t>(e));
    const auto table =
        b.exchange(std::as_bytes(std::span(&mine, 1)), Deadline::after(std::chrono::seconds(60)));
    for (int r = 0; r < n; ++r) {
      if (tw::testing::rank_is_local(r) &&
          board->arrived[r].load(std::memory_order_acquire) < static_cast<std::uint64_t>(e + 1))
        ++early;
      RoutingRecord got;
      std::memcpy(&got, table.data() + static_cast<std::size_t>(r) * sizeof(RoutingRecord),
                  sizeof(got));
      const RoutingRecord want = record_of(r, static_cast<std::uint64_t>(e));
      if (std::memcmp(&got, &want, sizeof(got)) != 0) ++wrong;
    }
  }
  EXPECT_EQ(early, 0) << "left a barrier before every rank had arrived" << what;
  EXPECT_EQ(wrong, 0) << "wrong records in the exchanged table" << what;
}

// check_exchanges on a TreeBarrier of fan-out k.
void exchange_epochs(const verbs::BootstrapConfig& c, int n, int k, long epochs, Board* board,
                     unsigned seed, const std::string& what, int expect_group = 0) {
  tw::testing::RankContext ctx(c, 64);
  TreeBarrier tb(*ctx.device, ctx.boot, sizeof(RoutingRecord), k);
  if (expect_group > 0) {
    EXPECT_EQ(tb.group(), expect_group) << what;
  }
  check_exchanges(tb, c.rank, n, epochs, board, seed, what);
  ctx.boot.barrier();
}

class TreeBarrierN : public ::testing::TestWithParam<int> {};

TEST_P(TreeBarrierN, ExchangeTenThousandEpochsWithRandomDelays) {
  const int n = GetParam();
  const long epochs = tw::testing::scaled(n <= 8 ? 10000 : 3000);
  Board* board = make_board();
  auto body = [&](const verbs::BootstrapConfig& c) {
    exchange_epochs(c, n, 3, epochs, board, static_cast<unsigned>(c.rank) * 7919U + 1, "");
  };
  tw::testing::expect_all_ok(run_ranks(n, body, {std::chrono::seconds(300), {}}));
  munmap(board, sizeof(Board));
}
INSTANTIATE_TEST_SUITE_P(Ranks, TreeBarrierN, ::testing::Values(1, 2, 3, 4, 5, 7, 8, 12, 16));

// Cut-through down phase: the table travels in 2-record segments (forced by
// TW_BARRIER_SEGMENT_BYTES), each forwarded as it arrives; every table is
// still complete and correct every epoch, and no rank leaves early.
TEST(TreeBarrier, SegmentedTableForwardedAsItArrives) {
  for (int n : {2, 5, 16}) {
    const long epochs = tw::testing::scaled(2000);
    Board* board = make_board();
    auto body = [&](const verbs::BootstrapConfig& c) {
      ::setenv("TW_BARRIER_SEGMENT_BYTES", "64", 1);  // this forked rank only
      exchange_epochs(c, n, 2, epochs, board, static_cast<unsigned>(c.rank) + 17U,
                      " (segmented, n=" + std::to_string(n) + ")");
    };
    tw::testing::expect_all_ok(run_ranks(n, body, {std::chrono::seconds(300), {}}));
    munmap(board, sizeof(Board));
  }
}

// Groups (one flat level per host, then the leaders' k-ary tree): still
// one tree, and every node's children cover its subtree's ranks in order,
// which the up phase relies on (a child forwards [lo, hi) in one write).
TEST(TreeShape, GroupsAreFlatUnderTheirLeader) {
  for (int n : {1, 2, 3, 7, 16, 100}) {
    for (int k : {1, 2, 4}) {
      for (int g : {1, 2, 3, 4, 8, n}) {
        const std::string what =
            " n=" + std::to_string(n) + " k=" + std::to_string(k) + " group=" + std::to_string(g);
        int roots = 0;
        for (int r = 0; r < n; ++r) {
          const TreeNode t = tree_node(r, n, k, g);
          if (t.parent < 0) ++roots;
          EXPECT_EQ(t.lo, r) << what;
          if (r % g != 0) {  // a member: a leaf under its group's first rank
            EXPECT_EQ(t.parent, r / g * g) << what;
            EXPECT_TRUE(t.children.empty()) << what;
          }
          int next = r + 1;
          for (int c : t.children) {
            const TreeNode ct = tree_node(c, n, k, g);
            EXPECT_EQ(ct.parent, r) << what;
            EXPECT_EQ(ct.lo, next) << what;
            EXPECT_EQ(ct.depth, t.depth + 1) << what;
            next = ct.hi;
          }
          EXPECT_EQ(next, t.hi) << "children do not cover rank " << r << "'s subtree" << what;
        }
        EXPECT_EQ(roots, 1) << what;
        EXPECT_EQ(tree_node(0, n, k, g).hi, n) << what;
      }
    }
  }
  // One group holding every rank is the flat tree: depth 1.
  EXPECT_EQ(tree_depth(16, 4, 16), 1);
  EXPECT_THROW(tree_node(0, 4, 2, 0), Error);
}

// Grouped trees carry the same exchange: groups of 3 under a binary tree of
// leaders, and one flat group. Rank 0's group is the job's: the other ranks
// ask for a different one here and must follow it.
TEST(TreeBarrier, GroupedTreeExchangesAndRankZeroDecides) {
  for (const auto& [n, group] : {std::pair{7, 3}, std::pair{16, 16}, std::pair{5, 2}}) {
    const long epochs = tw::testing::scaled(2000);
    Board* board = make_board();
    auto body = [&, n = n, group = group](const verbs::BootstrapConfig& c) {
      const int asked = c.rank == 0 ? group : 1 + group % 2;
      ::setenv("TW_BARRIER_GROUP", std::to_string(asked).c_str(), 1);  // this forked rank only
      exchange_epochs(c, n, 2, epochs, board, static_cast<unsigned>(c.rank) + 5U,
                      " (grouped, n=" + std::to_string(n) + " group=" + std::to_string(group) + ")",
                      group);
    };
    tw::testing::expect_all_ok(run_ranks(n, body, {std::chrono::seconds(300), {}}));
    munmap(board, sizeof(Board));
  }
}

TEST(TreeShape, AnyNAndKLargerThanN) {
  for (int n : {1, 2, 3, 7, 16, 100, 4097}) {
    for (int k : {1, 2, 3, 4, 8, 200}) {
      std::vector<int> parent_count(static_cast<std::size_t>(n), 0);
      int roots = 0;
      for (int r = 0; r < n; ++r) {
        const TreeNode t = tree_node(r, n, k);
        if (t.parent < 0) ++roots;
        EXPECT_LE(static_cast<int>(t.children.size()), k);
        EXPECT_EQ(t.lo, r);
        for (int c : t.children) {
          EXPECT_EQ(tree_node(c, n, k).parent, r);
          ++parent_count[static_cast<std::size_t>(c)];
        }
      }
      EXPECT_EQ(roots, 1);
      for (int r = 1; r < n; ++r)
        EXPECT_EQ(parent_count[static_cast<std::size_t>(r)], 1) << "n=" << n << " k=" << k;
    }
  }
  for (int n : {1, 2, 3, 7, 16, 100}) {
    for (int k : {2, 3, 4}) {
      int deepest = 0;
      for (int r = 0; r < n; ++r)
        deepest = std::max(deepest, tree_node(r, n, k).depth);
      EXPECT_EQ(tree_depth(n, k), deepest) << "n=" << n << " k=" << k;
    }
  }
  // Depth grows like log_k N.
  EXPECT_LE(tree_node(4095, 4096, 4).depth, 7);
}

TEST(TreeBarrier, RecordLargerThanTheSlotIsRefused) {
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c);
    try {
      TreeBarrier tb(*ctx.device, ctx.boot, kMaxRecordBytes + 1);
      ADD_FAILURE() << "accepted a record larger than the slot";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("larger than the " + std::to_string(kMaxRecordBytes) +
                                           "-byte slot"),
                std::string::npos)
          << e.what();
    }
  };
  tw::testing::expect_all_ok(run_ranks(1, body));
}

TEST(DisseminationBarrier, NoRankLeavesEarly) {
  for (int n : {1, 2, 3, 6}) {
    Board* board = make_board();
    const long epochs = tw::testing::scaled(5000);
    auto body = [&](const verbs::BootstrapConfig& c) {
      tw::testing::RankContext ctx(c, 64);
      DisseminationBarrier db(*ctx.device, ctx.boot);
      std::mt19937 rng(static_cast<unsigned>(c.rank) + 5);
      long early = 0;
      for (long e = 0; e < epochs; ++e) {
        if (rng() % 4 == 0) delay(rng);
        board->arrived[c.rank].store(static_cast<std::uint64_t>(e + 1), std::memory_order_release);
        db.wait(Deadline::after(std::chrono::seconds(60)));
        for (int r = 0; r < n; ++r)
          early += board->arrived[r].load() < static_cast<std::uint64_t>(e + 1) ? 1 : 0;
      }
      EXPECT_EQ(early, 0);
      ctx.boot.barrier();
    };
    tw::testing::expect_all_ok(run_ranks(n, body, {std::chrono::seconds(300), {}}));
    munmap(board, sizeof(Board));
  }
}

// The Bruck all-gather in the dissemination rounds: every table complete
// and in rank order every epoch, for powers of two and not (from N = 5 on,
// blocks that wrap past rank N - 1 travel as two writes), and N = 1.
class DisseminationExchangeN : public ::testing::TestWithParam<int> {};

TEST_P(DisseminationExchangeN, EveryRankGetsTheWholeTableEveryEpoch) {
  const int n = GetParam();
  Board* board = make_board();
  const long epochs = tw::testing::scaled(n <= 8 ? 3000 : 1000);
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    DisseminationBarrier db(*ctx.device, ctx.boot, sizeof(RoutingRecord));
    check_exchanges(db, c.rank, n, epochs, board, static_cast<unsigned>(c.rank) + 11U,
                    " (dissemination, n=" + std::to_string(n) + ")");
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(n, body, {std::chrono::seconds(300), {}}));
  munmap(board, sizeof(Board));
}
INSTANTIATE_TEST_SUITE_P(Ranks, DisseminationExchangeN, ::testing::Values(1, 2, 3, 5, 8, 13, 16));

TEST(DisseminationBarrier, RecordLargerThanTheSlotIsRefused) {
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c);
    try {
      DisseminationBarrier db(*ctx.device, ctx.boot, kMaxRecordBytes + 1);
      ADD_FAILURE() << "accepted a record larger than the slot";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("larger than the " + std::to_string(kMaxRecordBytes) +
                                           "-byte slot"),
                std::string::npos)
          << e.what();
    }
  };
  tw::testing::expect_all_ok(run_ranks(1, body));
}

// The victim died of SIGKILL; every other rank ended well.
void expect_only_killed(const std::vector<tw::testing::RankResult>& results, int victim) {
  for (const auto& r : results) {
    if (r.rank == victim) {
      EXPECT_EQ(r.signal, SIGKILL);
    } else {
      EXPECT_TRUE(r.ok()) << r.describe();
    }
  }
}

// Rank 3 dies at epoch 50: every other rank gets an error naming it.
TEST(TreeBarrier, KilledRankIsNamedByEveryOtherRank) {
  constexpr int kRanks = 6;
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    TreeBarrier tb(*ctx.device, ctx.boot, 0, 2);
    try {
      for (int e = 0; e < 1000; ++e) {
        if (c.rank == 3 && e == 50) std::raise(SIGKILL);
        tb.wait(Deadline::after(std::chrono::seconds(20)));
      }
      ADD_FAILURE() << "1000 barriers completed with a dead rank";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("rank 3 was lost"), std::string::npos) << e.what();
    }
  };
  const auto results = run_ranks(kRanks, body, {std::chrono::seconds(120), {}});
  expect_only_killed(results, 3);
}

// A rank that learns of a loss tells the others: every rank waiting in the
// dissemination barrier names the lost rank long before its deadline, also
// the ranks that do not wait on the reporter directly. (Rank 3 stands for
// the lost one: it never enters the barrier.)
TEST(DisseminationBarrier, AReportedLossReachesEveryRank) {
  constexpr int kRanks = 6, kReporter = 1, kLost = 3;
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    DisseminationBarrier db(*ctx.device, ctx.boot, sizeof(RoutingRecord));
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    if (c.rank != kLost) {
      try {
        if (c.rank == kReporter) db.report_lost(kLost, "the layer above saw it go");
        for (int e = 0; e < 1000; ++e)
          db.wait(deadline);
        ADD_FAILURE() << "1000 barriers completed without rank " << 3;
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("rank 3 was lost"), std::string::npos) << e.what();
        EXPECT_FALSE(deadline.expired()) << e.what();
      }
    }
    ctx.boot.barrier();  // no rank closes its endpoints while another still reports
  };
  tw::testing::expect_all_ok(run_ranks(kRanks, body, {std::chrono::seconds(120), {}}));
}

// The rank held responsible is alive and already waiting in the barrier (a
// layout it predicted differently): it hears the report too, long before its
// deadline, and is told it is the one named. Both barriers.
template <class Barrier>
void the_rank_held_responsible_hears_it() {
  constexpr int kRanks = 5, kReporter = 1, kBlamed = 2;
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    Barrier b(*ctx.device, ctx.boot, sizeof(RoutingRecord));
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    try {
      if (c.rank == kReporter) b.report_lost(kBlamed, "its packets disagree");
      for (int e = 0; e < 1000; ++e)
        b.wait(deadline);
      ADD_FAILURE() << "1000 barriers completed after a report";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("rank 2 was lost"), std::string::npos) << e.what();
      if (c.rank == kBlamed) {
        EXPECT_NE(std::string(e.what()).find("this rank"), std::string::npos) << e.what();
      }
      EXPECT_FALSE(deadline.expired()) << e.what();
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(kRanks, body, {std::chrono::seconds(120), {}}));
}
TEST(TreeBarrier, TheRankHeldResponsibleHearsIt) {
  the_rank_held_responsible_hears_it<TreeBarrier>();
}
TEST(DisseminationBarrier, TheRankHeldResponsibleHearsIt) {
  the_rank_held_responsible_hears_it<DisseminationBarrier>();
}

// Rank 3 dies: every other rank gets an error naming it, by the deadline.
// Survivors stay until all have reported, so no survivor's exit looks like a
// second death to the others.
TEST(DisseminationBarrier, KilledRankIsNamedByEveryOtherRank) {
  constexpr int kRanks = 5;
  void* mem = mmap(nullptr, sizeof(std::atomic<int>), PROT_READ | PROT_WRITE,
                   MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  auto* reported = new (mem) std::atomic<int>(0);
  auto body = [reported](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    DisseminationBarrier db(*ctx.device, ctx.boot);
    const Deadline deadline = Deadline::after(std::chrono::seconds(20));
    try {
      for (int e = 0; e < 1000; ++e) {
        if (c.rank == 3 && e == 50) std::raise(SIGKILL);
        db.wait(deadline);
      }
      ADD_FAILURE() << "1000 barriers completed with a dead rank";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("rank 3 was lost"), std::string::npos) << e.what();
      EXPECT_FALSE(deadline.expired()) << e.what();
    }
    reported->fetch_add(1);
    const Deadline stay = Deadline::after(std::chrono::seconds(30));
    while (reported->load() < kRanks - 1 && !stay.expired())
      std::this_thread::yield();
  };
  const auto results = run_ranks(kRanks, body, {std::chrono::seconds(120), {}});
  expect_only_killed(results, 3);
  munmap(mem, sizeof(std::atomic<int>));
}

// A program ends right after its last barrier: a rank that has finished
// may close its endpoints while a peer still waits in the last round for
// someone else. That is no loss (the tree is safe by its shape: a node
// leaves after its parent released it).
TEST(DisseminationBarrier, RanksThatLeaveAfterTheLastEpochFailNoOne) {
  for (int run = 0; run < 5; ++run) {
    auto body = [run](const verbs::BootstrapConfig& c) {
      tw::testing::RankContext ctx(c, 64);
      DisseminationBarrier db(*ctx.device, ctx.boot, sizeof(RoutingRecord));
      std::mt19937 rng(static_cast<unsigned>(c.rank * 7 + run));
      RoutingRecord mine{};
      for (int e = 0; e < 20; ++e) {
        if (rng() % 3 == 0) delay(rng);  // some ranks late into the last epochs
        (void)db.exchange(std::as_bytes(std::span(&mine, 1)),
                          Deadline::after(std::chrono::seconds(30)));
      }
    };  // and out: no bootstrap barrier first
    tw::testing::expect_all_ok(run_ranks(8, body, {std::chrono::seconds(120), {}}));
  }
}

// The choice follows the model: on an InfiniBand-like hop the dissemination
// exchange wins from a few ranks on and by far at thousands; on one host
// whose ranks outnumber its cores the tree's flat group wins.
TEST(ExchangeChoice, FollowsTheModel) {
  ModelParams ib = model_preset("ib");
  ib.segment = 8192;
  EXPECT_EQ(choose_exchange(2, kDefaultFanout, ib), ExchangeKind::tree);  // a tie: the tree
  EXPECT_EQ(choose_exchange(4096, kDefaultFanout, ib), ExchangeKind::dissemination);
  ModelParams host = model_preset("shm");
  host.cores = 2;
  host.switch_us = 5;
  EXPECT_EQ(choose_exchange(8, kDefaultFanout, host), ExchangeKind::tree);
  EXPECT_EQ(choose_exchange(16, kDefaultFanout, host), ExchangeKind::tree);
}

// TW_EXCHANGE forces one, and rank 0's value is the job's.
TEST(ExchangeChoice, TheEnvironmentForcesOneAndRankZeroDecides) {
  auto body = [](const verbs::BootstrapConfig& c) {
    setenv("TW_EXCHANGE", c.rank == 0 ? "dissemination" : "tree", 1);
    tw::testing::RankContext ctx(c, 64);
    MadeExchange m = make_exchange(*ctx.device, ctx.boot, sizeof(RoutingRecord), kDefaultFanout);
    EXPECT_EQ(m.kind, ExchangeKind::dissemination);
    RoutingRecord mine{};
    mine.rank = c.rank;
    const auto table = m.exchange->exchange(std::as_bytes(std::span(&mine, 1)),
                                            Deadline::after(std::chrono::seconds(30)));
    ASSERT_EQ(table.size(), 3 * sizeof(RoutingRecord));
    for (int r = 0; r < 3; ++r) {
      RoutingRecord got;
      std::memcpy(&got, table.data() + r * sizeof(got), sizeof(got));
      EXPECT_EQ(got.rank, r);
    }
    EXPECT_GT(m.exchange->queue_pairs(), 0);
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(3, body));
}

}  // namespace
}  // namespace tw::barrier
