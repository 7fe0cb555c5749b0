// tw-accuracy --frame (see frame_accuracy.hpp). Each job is a local job of
// N forked ranks (support/local_job.hpp); rank 0 shows the VDS, measures,
// draws every layer again and compares the frame with the float64
// reference, and leaves its result and framebuffer in memory shared with
// the parent.
#include "frame_accuracy.hpp"

#include <fmt/core.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "canvas.hpp"
#include "frame_accuracy_rows.hpp"
#include "local_job.hpp"
#include "report.hpp"
#include "scenes.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace tw::bench {
namespace {

// One shared mapping for a job's outcome and its framebuffer.
class Outbox {
 public:
  explicit Outbox(std::size_t fb_bytes) : bytes_(sizeof(Outcome) + fb_bytes) {
    void* p = mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED)
      throw_errno("mmap", errno, "tw-accuracy --frame: the results' shared memory");
    base_ = static_cast<std::byte*>(p);
  }
  ~Outbox() { munmap(base_, bytes_); }
  Outbox(const Outbox&) = delete;
  Outbox& operator=(const Outbox&) = delete;
  Outcome& outcome() noexcept { return *reinterpret_cast<Outcome*>(base_); }
  std::byte* framebuffer() noexcept { return base_ + sizeof(Outcome); }

 private:
  std::size_t bytes_;
  std::byte* base_;
};

void compare(const Job& job, const std::vector<support::SceneLayer>& layers,
             const pipeline::Framebuffer& fb, std::size_t pixels, Outcome& out) {
  const support::Reference ref = support::scene_reference(job.scene, layers, pixels);
  const bool f32 = fb.format == PixelFormat::rgba32f;
  double sum = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    bool differs = false;
    for (std::size_t c = 0; c < 4; ++c) {
      const double want = ref.rgba[4 * i + c];
      const double got =
          f32 ? reinterpret_cast<const float*>(fb.color.data())[4 * i + c]
              : static_cast<double>(std::to_integer<std::uint8_t>(fb.color[4 * i + c])) / 255.0;
      const double e = std::abs(got - want) * 255.0;
      out.max_lsb = std::max(out.max_lsb, e);
      sum += e;
      differs = differs || e > 0;
      if (f32 && std::abs(want) >= std::numeric_limits<float>::min())
        out.max_relative = std::max(out.max_relative, std::abs(got - want) / std::abs(want));
    }
    if (!ref.depth.empty() && (differs || fb.depth[i] != ref.depth[i])) ++out.mismatched;
  }
  out.mean_lsb = sum / (4.0 * static_cast<double>(pixels));
}

int rank_main(const verbs::BootstrapConfig& c, const Job& job, const FrameAccuracyOptions& o,
              Outbox& box) {
  verbs::Bootstrap boot(c);
  auto dev = verbs::Device::open("", verbs::DeviceOptions{c.rank, c.job_key});
  pipeline::PipelineConfig cfg;
  cfg.op = job.op;
  cfg.format = support::scene_format(job.scene);
  cfg.vds_width = o.width;
  cfg.vds_height = o.height;
  cfg.tile_width = std::min(256, o.width);
  cfg.tile_height = std::min(256, o.height);
  cfg.error_budget_lsb = job.budget;
  pipeline::Pipeline pipe(*dev, boot, cfg);
  const support::SceneLayer mine = support::scene_layer(job.scene, c.rank, o.width, o.height);
  pipeline::SourceImage img;
  img.format = cfg.format;
  img.width = o.width;
  img.height = o.height;
  img.color = mine.color();
  img.depth = mine.depth.empty() ? nullptr : mine.depth.data();
  img.layer = c.rank;
  const pipeline::Framebuffer* fb = nullptr;
  const auto frame = [&] {
    fb = pipe.composite(img, Deadline::after(std::chrono::seconds(120)));
    return static_cast<double>(pipe.stats().total_ns) / 1e6;
  };
  double warm_ms = 0;
  for (int f = 0; f < o.warmup; ++f)
    warm_ms = frame();
  // Enough frames to run min_seconds, the same count on every rank.
  double slowest = warm_ms;
  for (const auto& b : boot.allgather(std::as_bytes(std::span(&warm_ms, 1)))) {
    double v;
    std::memcpy(&v, b.data(), sizeof(v));
    slowest = std::max(slowest, v);
  }
  const int count =
      std::clamp(static_cast<int>(o.min_seconds * 1e3 / std::max(slowest, 1e-3)), o.frames, 5000);
  std::vector<double> ms;
  for (int f = 0; f < count; ++f)
    ms.push_back(frame());
  const pipeline::FrameStats& st = pipe.stats();
  const auto sent = boot.allgather(std::as_bytes(std::span(st.bytes_sent_by_format)));
  if (c.rank == 0) {
    Outcome& out = box.outcome();
    out = Outcome{};
    for (const auto& b : sent) {
      std::uint64_t by[3];
      std::memcpy(by, b.data(), sizeof(by));
      for (int k = 0; k < 3; ++k) {
        out.wire_by_format[k] += by[k];
        out.wire_bytes += by[k];
      }
    }
    const Stats t = summarize(ms);
    out.frame_ms_median = t.median;
    out.frame_ms_min = t.min;
    out.intermediate = st.intermediate;
    out.bound_lsb = support::scene_is_depth(job.scene) ? 0.0 : st.error_bound_lsb;
    std::vector<support::SceneLayer> all;
    for (int r = 0; r < c.size; ++r)
      all.push_back(support::scene_layer(job.scene, r, o.width, o.height));
    const std::size_t pixels =
        static_cast<std::size_t>(o.width) * static_cast<std::size_t>(o.height);
    compare(job, all, *fb, pixels, out);
    std::memcpy(box.framebuffer(), fb->color.data(), fb->color.size());
    out.done = true;
  }
  boot.barrier();
  return 0;
}

std::vector<Job> jobs_of(const FrameAccuracyOptions& o) {
  std::vector<Job> v;
  const auto wanted = [&](support::Scene s) {
    return o.scenes.empty() ||
           std::find(o.scenes.begin(), o.scenes.end(), support::scene_name(s)) != o.scenes.end();
  };
  for (Operator op : {Operator::under, Operator::over})
    for (int n : o.ranks)
      if (n > 0)
        for (const auto& [budget, name] :
             {std::pair{pipeline::PipelineConfig::kSpeedFirst, std::string("speed")},
              std::pair{0.55, std::string("0.55")}, std::pair{0.501, std::string("0.501")}})
          v.push_back({op, n, support::Scene::random, budget, name});
  for (support::Scene s : {support::Scene::alternating, support::Scene::saturated,
                           support::Scene::gaps, support::Scene::thin})
    for (Operator op : {Operator::under, Operator::over})
      if (wanted(s)) v.push_back({op, o.hard_ranks, s, 0.55, "0.55"});
  for (support::Scene s : {support::Scene::depth_ties, support::Scene::depth_nan})
    if (wanted(s)) v.push_back({Operator::depth, o.hard_ranks, s, 0.55, "0.55"});
  if (wanted(support::Scene::denormal))
    v.push_back({Operator::under, o.hard_ranks, support::Scene::denormal, 0.55, "0.55"});
  return v;
}

// The same operator, layer count and scene (any budget).
bool same_case(const Job& a, const Job& b) {
  return a.op == b.op && a.ranks == b.ranks && a.scene == b.scene;
}

std::size_t index_of(const std::vector<Job>& jobs, const Job& j) {
  for (std::size_t k = 0; k < jobs.size(); ++k)
    if (same_case(jobs[k], j) && jobs[k].budget_name == j.budget_name) return k;
  return jobs.size();
}

}  // namespace

int frame_accuracy(const FrameAccuracyOptions& o) {
  const std::size_t pixels = static_cast<std::size_t>(o.width) * static_cast<std::size_t>(o.height);
  Outbox box(pixels * 16);
  std::vector<Row> rows;
  // over and under of the same random scene: kept to compare with each other.
  std::vector<std::byte> under_frame;
  std::optional<double> over_vs_under_lsb;
  double over_vs_under_bound = 0;
  bool all_ok = true;
  // The sweep `rounds` times over, interleaved; the hard cases once.
  std::vector<Job> jobs;
  const std::vector<Job> all = jobs_of(o);
  for (int round = 0; round < std::max(1, o.rounds); ++round)
    for (const Job& j : all)
      if (round == 0 || j.scene == support::Scene::random) jobs.push_back(j);
  std::vector<std::vector<double>> times(all.size());
  for (const Job& job : jobs) {
    box.outcome().done = false;
    const support::LocalJob lj = support::fork_local_job(
        job.ranks, [&](const verbs::BootstrapConfig& c) { return rank_main(c, job, o, box); },
        std::chrono::seconds(600));
    Row row{job, box.outcome(), 0};
    bool ok = row.out.done && !lj.timed_out && lj.started;
    for (const support::RankExit& e : lj.ranks)
      ok = ok && e.ok();
    if (!ok) {
      fmt::print(stderr, "tw-accuracy --frame: the job {} N={} {} budget {} failed\n",
                 compositor::operator_name(job.op), job.ranks, support::scene_name(job.scene),
                 job.budget_name);
      all_ok = false;
      continue;
    }
    std::vector<double>& t = times[index_of(all, job)];
    t.push_back(row.out.frame_ms_median);
    if (t.size() > 1) continue;  // a later round: its time only
    const bool within = support::scene_is_depth(job.scene)
                            ? row.out.mismatched == 0
                            : row.out.max_lsb <= row.out.bound_lsb + 1e-9;
    all_ok = all_ok && within;
    // The comparison pair: the hard-case layer count, random, default budget.
    if (job.scene == support::Scene::random && job.ranks == o.hard_ranks &&
        job.budget_name == "0.55") {
      const std::size_t bytes = pixels * 4;
      if (job.op == Operator::under) {
        under_frame.assign(box.framebuffer(), box.framebuffer() + bytes);
        over_vs_under_bound = row.out.bound_lsb;
      } else if (!under_frame.empty()) {
        double worst = 0;
        for (std::size_t i = 0; i < bytes; ++i)
          worst = std::max(worst, std::abs(std::to_integer<int>(box.framebuffer()[i]) -
                                           std::to_integer<int>(under_frame[i])) *
                                      1.0);
        over_vs_under_lsb = worst;
        over_vs_under_bound += row.out.bound_lsb;
        all_ok = all_ok && worst <= over_vs_under_bound + 1e-9;
      }
    }
    rows.push_back(row);
  }
  // Each row's time: the median over its rounds; against speed-first of the same case.
  for (Row& r : rows)
    r.out.frame_ms_median = summarize(times[index_of(all, r.job)]).median;
  for (Row& r : rows)
    for (const Row& s : rows)
      if (same_case(s.job, r.job) && s.job.budget_name == "speed")
        r.speed_ratio = r.out.frame_ms_median / s.out.frame_ms_median;
  print_frame_accuracy(o, rows, over_vs_under_lsb, over_vs_under_bound);
  return all_ok ? 0 : 1;
}

}  // namespace tw::bench
