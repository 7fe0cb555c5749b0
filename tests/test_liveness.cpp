// A killed rank is named by every survivor as "peer lost", long before any
// deadline, wherever the survivors wait: in a bootstrap collective, in each
// barrier, in a frame's record exchange, while peers connect and in the
// middle of a frame's stages. On rxe the device reports nothing for a killed peer; the job's
// liveness connections (verbs/job/src/liveness.hpp) do. Each test prints how
// long after the victim's death each survivor knew (ctest -R Liveness -V).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/barrier/dissemination_barrier.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/verbs/channel.hpp"

namespace tw {
namespace {

constexpr int kMaxRanks = 8;

// Shared by the forked ranks: when the victim died, and what each survivor
// saw and when.
struct Losses {
  std::atomic<std::int64_t> died_ns;
  std::atomic<int> reported;
  std::int64_t seen_ns[kMaxRanks];
  bool expired[kMaxRanks];
  char text[kMaxRanks][400];
};

class LossJob {
 public:
  // leave: survivors leave as soon as they have seen the loss, as a real
  // program does, so a slower one may see a faster one's connections break
  // first (and must still name the victim).
  LossJob(int ranks, int victim, bool leave = false)
      : ranks_(ranks), victim_(victim), leave_(leave) {
    void* mem =
        mmap(nullptr, sizeof(Losses), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    losses_ = new (mem) Losses{};
  }
  ~LossJob() { munmap(losses_, sizeof(Losses)); }
  LossJob(const LossJob&) = delete;
  LossJob& operator=(const LossJob&) = delete;

  bool is_victim(int rank) const { return rank == victim_; }
  [[noreturn]] void die() {
    losses_->died_ns.store(now_ns());
    std::raise(SIGKILL);
    std::abort();
  }
  // A survivor's error: must say "peer lost", name the victim, and come
  // before the deadline. Then it stays until every survivor has reported,
  // so no survivor's exit looks like a second death to the others.
  void saw(int rank, const std::string& what, const Deadline& deadline) {
    losses_->seen_ns[rank] = now_ns();
    losses_->expired[rank] = deadline.expired();
    std::snprintf(losses_->text[rank], sizeof(losses_->text[rank]), "%s", what.c_str());
    EXPECT_NE(what.find("peer lost"), std::string::npos) << what;
    EXPECT_NE(what.find("rank " + std::to_string(victim_)), std::string::npos) << what;
    EXPECT_FALSE(deadline.expired()) << "named only at the deadline: " << what;
    losses_->reported.fetch_add(1);
    if (leave_) return;
    const Deadline stay = Deadline::after(std::chrono::seconds(60));
    while (losses_->reported.load() < ranks_ - 1 && !stay.expired())
      std::this_thread::yield();
  }
  // Runs `work` (which should never end while every rank lives) and
  // expects it to throw the loss, as saw() checks it.
  template <typename Work>
  void expect_loss(int rank, const Deadline& deadline, Work&& work) {
    try {
      work();
      ADD_FAILURE() << "rank " << rank << " went on without rank " << victim_;
    } catch (const Error& e) {
      saw(rank, e.what(), deadline);
    }
  }
  void run(const tw::testing::RankBody& body) {
    const auto results = tw::testing::run_ranks(ranks_, body, {std::chrono::seconds(180), {}});
    double worst_ms = 0;
    for (const auto& r : results) {
      if (r.rank == victim_) {
        EXPECT_EQ(r.signal, SIGKILL) << r.describe();
        continue;
      }
      EXPECT_TRUE(r.ok()) << r.describe() << ": " << losses_->text[r.rank];
      const double ms =
          static_cast<double>(losses_->seen_ns[r.rank] - losses_->died_ns.load()) / 1e6;
      worst_ms = std::max(worst_ms, ms);
      std::printf("rank %d knew %.1f ms after rank %d died: %s\n", r.rank, ms, victim_,
                  losses_->text[r.rank]);
    }
    std::printf("slowest survivor: %.1f ms\n", worst_ms);
    ::testing::Test::RecordProperty("slowest_survivor_ms", std::to_string(worst_ms));
  }

 private:
  int ranks_, victim_;
  bool leave_ = false;
  Losses* losses_ = nullptr;
};

TEST(Liveness, AKilledRankIsNamedInABootstrapCollective) {
  LossJob job(4, 3);
  job.run([&](const verbs::BootstrapConfig& c) {
    verbs::Bootstrap boot(c);
    if (job.is_victim(c.rank)) job.die();
    const Deadline deadline = Deadline::after(c.timeout);
    job.expect_loss(c.rank, deadline, [&] {
      for (int i = 0; i < 1000; ++i)
        (void)boot.allgather(std::as_bytes(std::span(&i, 1)));
    });
  });
}

TEST(Liveness, AKilledRankIsNamedInTheTreeBarrier) {
  LossJob job(5, 3);
  job.run([&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    barrier::TreeBarrier tb(*ctx.device, ctx.boot, 0, 2);
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    job.expect_loss(c.rank, deadline, [&] {
      for (int e = 0; e < 100'000; ++e) {
        if (job.is_victim(c.rank) && e == 20) job.die();
        tb.wait(deadline);
      }
    });
  });
}

TEST(Liveness, AKilledRankIsNamedInTheDisseminationExchange) {
  LossJob job(5, 3);
  job.run([&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    barrier::DisseminationBarrier db(*ctx.device, ctx.boot, 8);
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    job.expect_loss(c.rank, deadline, [&] {
      for (std::uint64_t e = 0; e < 100'000; ++e) {
        if (job.is_victim(c.rank) && e == 20) job.die();
        (void)db.exchange(std::as_bytes(std::span(&e, 1)), deadline);
      }
    });
  });
}

// Two ranks die at once: each survivor's hub knows both lost (not only the
// first the liveness heard of), so a wait on the second dead peer ends
// when its loss is known, not at its deadline; each is named with what was
// seen of it.
TEST(Liveness, TwoDeadPeersAreBothNamedBeforeTheDeadline) {
  void* mem = mmap(nullptr, sizeof(std::atomic<int>), PROT_READ | PROT_WRITE,
                   MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(mem, MAP_FAILED);
  auto* done = new (mem) std::atomic<int>(0);
  const auto results = tw::testing::run_ranks(
      4,
      [&](const verbs::BootstrapConfig& c) {
        tw::testing::RankContext ctx(c, 64);
        verbs::ChannelHub hub(*ctx.cq);
        hub.watch(ctx.boot);
        ctx.boot.barrier();
        if (c.rank >= 2) {
          std::raise(SIGKILL);
          std::abort();
        }
        const Deadline deadline = Deadline::after(std::chrono::seconds(20));
        while (!(hub.lost(2) && hub.lost(3)) && !deadline.expired())
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        EXPECT_TRUE(hub.lost(2)) << "rank " << c.rank << " never knew rank 2 lost";
        EXPECT_TRUE(hub.lost(3)) << "rank " << c.rank << " never knew rank 3 lost";
        EXPECT_FALSE(deadline.expired());
        for (const int dead : {2, 3})
          EXPECT_NE(ctx.boot.lost_reason(dead).find("rank " + std::to_string(dead)),
                    std::string::npos)
              << ctx.boot.lost_reason(dead);
        // The root relays the losses: it stays until the other survivor knows.
        done->fetch_add(1);
        const Deadline stay = Deadline::after(std::chrono::seconds(30));
        while (done->load() < 2 && !stay.expired())
          std::this_thread::yield();
      },
      {std::chrono::seconds(120), {}});
  for (const auto& r : results) {
    if (r.rank >= 2)
      EXPECT_EQ(r.signal, SIGKILL) << r.describe();
    else
      EXPECT_TRUE(r.ok()) << r.describe();
  }
  munmap(mem, sizeof(std::atomic<int>));
}

pipeline::PipelineConfig frame_config() {
  pipeline::PipelineConfig cfg;
  cfg.vds_width = 256;
  cfg.vds_height = 128;
  cfg.tile_width = cfg.tile_height = 64;
  cfg.packet_bytes = 4096;
  return cfg;
}

// Every rank's whole-VDS image: every tile's chain passes every rank.
struct FrameImage {
  std::vector<std::uint8_t> px;
  pipeline::SourceImage view;
  explicit FrameImage(int rank)
      : px(std::size_t{256} * 128 * 4, static_cast<std::uint8_t>(40 + 10 * rank)) {
    view.width = 256;
    view.height = 128;
    view.color = px.data();
    view.layer = rank;
  }
};

// Exchanged frames until the victim dies before its frame `dies_at`; with
// `others_late`, every rank but the root comes to each frame 5 ms late (a
// render, as tw-demo's), so the root learns of the death first and leaves
// while the others still write to it. A perturbation, not a synchronisation.
void frames_until_the_victim_dies(LossJob& job, int dies_at, bool others_late) {
  job.run([&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    pipeline::Pipeline pipe(*ctx.device, ctx.boot, frame_config());
    const FrameImage img(c.rank);
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    job.expect_loss(c.rank, deadline, [&] {
      for (int f = 0; f < 1000; ++f) {
        if (job.is_victim(c.rank) && f == dies_at) job.die();
        if (others_late && c.rank != 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
        (void)pipe.composite(img.view, deadline);
      }
    });
  });
}

// The victim dies before its third frame's exchange: the survivors wait in
// the record exchange.
TEST(Liveness, AKilledRankIsNamedInAFramesExchange) {
  LossJob job(4, 2);
  frames_until_the_victim_dies(job, 2, false);
}

// As a job started by hand: the survivors leave the moment they know, so
// the first to know tears its connections down while the others may still
// be writing to it; each must still name the victim, not the survivor that
// left (the job's liveness names the first loss: Bootstrap::blame). A race,
// so a few jobs.
TEST(Liveness, SurvivorsThatLeaveAtOnceStillNameTheKilledRank) {
  for (int job_no = 0; job_no < 5; ++job_no) {
    LossJob job(4, 2, true);
    frames_until_the_victim_dies(job, 20, true);
  }
}

// With a predicted layout there is no exchange: the survivors are already
// waiting for the victim's packets when it dies (in its predictor, the
// first thing its frame does).
// Every rank predicts the same layout (no exchange) and composites until
// the victim dies in its predictor at frame `dies_at`.
void predicted_frames_until_the_victim_dies(LossJob& job, std::uint32_t dies_at) {
  job.run([&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    pipeline::PipelineConfig cfg = frame_config();
    const bool victim = job.is_victim(c.rank);
    cfg.predictor = [&job, victim, dies_at](std::uint32_t frame,
                                            std::span<pipeline::Declaration> out) {
      if (victim && frame == dies_at) job.die();
      for (std::size_t r = 0; r < out.size(); ++r)
        out[r] = {{0, 0, 256, 128}, static_cast<std::int32_t>(r)};
    };
    pipeline::Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const FrameImage img(c.rank);
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    job.expect_loss(c.rank, deadline, [&] {
      for (int f = 0; f < 1000; ++f)
        (void)pipe.composite(img.view, deadline);
    });
  });
}

TEST(Liveness, AKilledRankIsNamedInTheMiddleOfAFrame) {
  LossJob job(4, 2);
  predicted_frames_until_the_victim_dies(job, 2);
}

// Connections on demand: the victim dies before its first frame connects
// (in its predictor, again with no exchange), so the survivors are in the
// rendezvous for their first connections, or posting to its listener.
TEST(Liveness, AKilledRankIsNamedWhileItsPeersConnect) {
  LossJob job(4, 2);
  predicted_frames_until_the_victim_dies(job, 0);
}

}  // namespace
}  // namespace tw
