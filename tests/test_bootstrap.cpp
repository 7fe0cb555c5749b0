// Bootstrap: collectives, environment parsing, and refusing strangers.
#include <gtest/gtest.h>

#include <cstdlib>

#include "multiprocess.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/verbs/bootstrap.hpp"

namespace tw::verbs {
namespace {

using tw::testing::run_ranks;

TEST(Bootstrap, AllgatherAndAlltoallOfVariableBlobs) {
  auto body = [](const BootstrapConfig& c) {
    Bootstrap b(c);
    Blob mine(static_cast<std::size_t>(c.rank) * 3 + 1, static_cast<std::byte>(c.rank));
    const auto all = b.allgather(mine);
    ASSERT_EQ(all.size(), static_cast<std::size_t>(c.size));
    for (int r = 0; r < c.size; ++r) {
      ASSERT_EQ(all[static_cast<std::size_t>(r)].size(), static_cast<std::size_t>(r) * 3 + 1);
      EXPECT_EQ(all[static_cast<std::size_t>(r)][0], static_cast<std::byte>(r));
    }
    std::vector<Blob> out(static_cast<std::size_t>(c.size));
    for (int j = 0; j < c.size; ++j)
      out[static_cast<std::size_t>(j)] = {static_cast<std::byte>(c.rank),
                                          static_cast<std::byte>(j)};
    const auto in = b.alltoall(out);
    for (int i = 0; i < c.size; ++i) {
      ASSERT_EQ(in[static_cast<std::size_t>(i)].size(), 2U);
      EXPECT_EQ(in[static_cast<std::size_t>(i)][0], static_cast<std::byte>(i));
      EXPECT_EQ(in[static_cast<std::size_t>(i)][1], static_cast<std::byte>(c.rank));
    }
    b.barrier();
  };
  for (int n : {1, 2, 5})
    tw::testing::expect_all_ok(run_ranks(n, body));
}

// Collectives travel packed, one frame a rank, with empty blobs left out:
// an alltoall among neighbours (a ring, and one rank that sends nothing)
// and an allgather where some ranks have nothing arrive whole and in
// place, every byte checked, blobs large enough to span many socket reads.
TEST(Bootstrap, SparseCollectivesArriveWhole) {
  auto body = [](const BootstrapConfig& c) {
    Bootstrap b(c);
    const auto n = static_cast<std::size_t>(c.size);
    const auto me = static_cast<std::size_t>(c.rank);
    const auto byte_of = [](std::size_t from, std::size_t to, std::size_t i) {
      return static_cast<std::byte>((from * 31 + to * 7 + i) & 0xFF);
    };
    const auto size_of = [](std::size_t from) { return from % 2 == 0 ? 0 : 70000 + from; };
    Blob mine(size_of(me));
    for (std::size_t i = 0; i < mine.size(); ++i)
      mine[i] = byte_of(me, 0, i);
    const auto all = b.allgather(mine);
    ASSERT_EQ(all.size(), n);
    for (std::size_t r = 0; r < n; ++r) {
      ASSERT_EQ(all[r].size(), size_of(r)) << "rank " << r;
      for (std::size_t i = 0; i < all[r].size(); ++i)
        ASSERT_EQ(all[r][i], byte_of(r, 0, i)) << "rank " << r << " byte " << i;
    }
    // Each rank sends to its two ring neighbours, except the last, which sends nothing.
    const auto sends = [n](std::size_t from, std::size_t to) {
      return from != n - 1 && to != from && (to == (from + 1) % n || (to + 1) % n == from);
    };
    std::vector<Blob> out(n);
    for (std::size_t j = 0; j < n; ++j)
      if (sends(me, j)) {
        out[j].resize(1000 + j);
        for (std::size_t i = 0; i < out[j].size(); ++i)
          out[j][i] = byte_of(me, j, i);
      }
    const auto in = b.alltoall(out);
    ASSERT_EQ(in.size(), n);
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(in[i].size(), sends(i, me) ? 1000 + me : 0) << "from rank " << i;
      for (std::size_t k = 0; k < in[i].size(); ++k)
        ASSERT_EQ(in[i][k], byte_of(i, me, k)) << "from rank " << i << " byte " << k;
    }
    b.barrier();
  };
  for (int n : {2, 3, 6})
    tw::testing::expect_all_ok(run_ranks(n, body));
}

TEST(Bootstrap, WrongJobKeyIsRefused) {
  auto body = [](BootstrapConfig c) {
    c.timeout = std::chrono::seconds(3);
    if (c.rank == 1) c.job_key = "some-other-job";
    try {
      Bootstrap b(c);
      ADD_FAILURE() << "rank " << c.rank << " joined a job with a mismatched key";
    } catch (const Error& e) {
      const std::string m = e.what();
      if (c.rank == 1) {
        EXPECT_NE(m.find("wrong job key"), std::string::npos) << m;
      } else {
        EXPECT_NE(m.find("missing: 1"), std::string::npos) << m;
      }
    }
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

TEST(Bootstrap, EnvironmentOfTwRunAndMpirun) {
  setenv("TW_RANK", "2", 1);
  setenv("TW_SIZE", "4", 1);
  setenv("TW_ROOT", "127.0.0.1:4567", 1);
  setenv("TW_JOB_KEY", "k", 1);
  BootstrapConfig c = BootstrapConfig::from_environment();
  EXPECT_EQ(c.rank, 2);
  EXPECT_EQ(c.size, 4);
  EXPECT_EQ(c.root_port, 4567);
  EXPECT_EQ(c.job_key, "k");
  unsetenv("TW_RANK");
  unsetenv("TW_SIZE");
  setenv("OMPI_COMM_WORLD_RANK", "1", 1);
  setenv("OMPI_COMM_WORLD_SIZE", "3", 1);
  c = BootstrapConfig::from_environment();
  EXPECT_EQ(c.rank, 1);
  EXPECT_EQ(c.size, 3);
  setenv("OMPI_COMM_WORLD_RANK", "3", 1);
  EXPECT_THROW(BootstrapConfig::from_environment(), Error);
  unsetenv("OMPI_COMM_WORLD_RANK");
  unsetenv("OMPI_COMM_WORLD_SIZE");
  setenv("TW_ROOT", "nonsense", 1);
  setenv("TW_RANK", "0", 1);
  setenv("TW_SIZE", "2", 1);
  EXPECT_THROW(BootstrapConfig::from_environment(), Error);
  unsetenv("TW_ROOT");
  EXPECT_THROW(BootstrapConfig::from_environment(), Error);  // 2 ranks need a rendezvous
  unsetenv("TW_RANK");
  unsetenv("TW_SIZE");
  unsetenv("TW_JOB_KEY");
  c = BootstrapConfig::from_environment();
  EXPECT_EQ(c.size, 1);
}

TEST(Bootstrap, FirstHostOfASlurmHostlist) {
  EXPECT_EQ(first_host_of("node[03-05,07],login1"), "node03");
  EXPECT_EQ(first_host_of("node[7]"), "node7");
  EXPECT_EQ(first_host_of("a,b"), "a");
  EXPECT_EQ(first_host_of("localhost"), "localhost");
  EXPECT_THROW(first_host_of("node[03"), Error);
}

// srun's variables without TW_ROOT: every rank of a step finds the same
// root (its first node, a port from the job and step), another step another.
TEST(Bootstrap, SlurmStepGivesTheRoot) {
  setenv("SLURM_JOB_ID", "4711", 1);
  setenv("SLURM_STEP_ID", "2", 1);
  setenv("SLURM_NTASKS", "3", 1);
  setenv("SLURM_STEP_NODELIST", "node[03-05]", 1);
  setenv("SLURM_PROCID", "1", 1);
  const BootstrapConfig a = BootstrapConfig::from_environment();
  setenv("SLURM_PROCID", "2", 1);
  const BootstrapConfig b = BootstrapConfig::from_environment();
  setenv("SLURM_STEP_ID", "3", 1);
  const BootstrapConfig c = BootstrapConfig::from_environment();
  for (const char* v :
       {"SLURM_JOB_ID", "SLURM_STEP_ID", "SLURM_NTASKS", "SLURM_STEP_NODELIST", "SLURM_PROCID"})
    unsetenv(v);
  EXPECT_EQ(a.rank, 1);
  EXPECT_EQ(b.rank, 2);
  EXPECT_EQ(a.size, 3);
  EXPECT_EQ(a.root_host, "node03");
  EXPECT_EQ(a.root_port, b.root_port);
  EXPECT_GE(a.root_port, 20000);
  EXPECT_LT(a.root_port, 32000);
  EXPECT_EQ(a.job_key, "slurm-4711.2");
  EXPECT_EQ(a.job_key, b.job_key);
  EXPECT_NE(c.job_key, a.job_key);
}

// A launcher's own collectives carry every call; nothing listens.
TEST(Bootstrap, GivenCollectivesCarryTheCalls) {
  struct Echo final : BootstrapCollectives {
    int* calls;
    explicit Echo(int* c) : calls(c) {}
    std::vector<Blob> allgather(std::span<const std::byte> mine) override {
      ++*calls;
      return {Blob(mine.begin(), mine.end())};
    }
    std::vector<Blob> alltoall(const std::vector<Blob>& to_peer) override {
      ++*calls;
      return to_peer;
    }
    void barrier() override { ++*calls; }
  };
  int calls = 0;
  BootstrapConfig one;
  one.job_key = "given";
  Bootstrap b(one, std::make_unique<Echo>(&calls));
  const Blob x{std::byte{7}};
  EXPECT_EQ(b.allgather(x).at(0), x);
  EXPECT_EQ(b.alltoall({x}).at(0), x);
  b.barrier();
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(b.job_key(), "given");
  EXPECT_THROW(Bootstrap(one, nullptr), Error);
  BootstrapConfig wrong;
  wrong.rank = 3;
  wrong.size = 2;
  EXPECT_THROW(Bootstrap(wrong, std::make_unique<Echo>(&calls)), Error);
}

}  // namespace
}  // namespace tw::verbs
