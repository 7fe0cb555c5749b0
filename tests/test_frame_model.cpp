// tw-model's arithmetic: the paper's terms and the reproduction of its
// tables, tilewire's frame model on hand-computed cases, layout shapes, the
// strict JSON readers and the fit to benchmark reports.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "tilewire/compositor/precision.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/model/frame_model.hpp"
#include "tilewire/model/layout_file.hpp"
#include "tilewire/model/measured_fit.hpp"
#include "tilewire/model/model_config.hpp"
#include "tilewire/model/paper.hpp"

namespace {

using namespace tw::model;

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const tw::Error& e) {
    return e.what();
  }
  return "(no error)";
}

// A directory removed at the end of the test.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    char tmpl[] = "/tmp/tw-model-test-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path / name) << text;
    return (path / name).string();
  }
};

TEST(PaperModel, TermsByHand) {
  // Table 1, N = 16, at the stated 495 MB/s: 1280 x 1024 x 3 B = 3,932,160 B
  // = 960 packets of 4096 B.
  const PaperTerms t = paper_terms(1280, 1024, 16, PaperParams{});
  EXPECT_EQ(t.packets, 960);
  EXPECT_NEAR(t[PaperColumn::compositing], (960 + 15) * 10e-3, 1e-9);
  EXPECT_NEAR(t[PaperColumn::display], 3932160 / 495e6 * 1e3, 1e-9);
  EXPECT_NEAR(t[PaperColumn::sync_max], t[PaperColumn::display] / 2, 1e-12);
  EXPECT_NEAR(t[PaperColumn::latency_min], 9.75 + 7.943758, 1e-5);
  EXPECT_NEAR(t[PaperColumn::latency_max], 3.971879 + 2 * 7.943758 + 9.75, 1e-5);
  // A packet that does not divide the image: p rounds up.
  PaperParams p;
  p.packet_bytes = 5000;
  EXPECT_EQ(paper_terms(100, 100, 1, p).packets, 6);  // 30,000 B
}

TEST(PaperModel, PublishedFiguresAgreeWithinTheirLastDigit) {
  EXPECT_TRUE((Published{9.8, 1}.agrees(9.75)));
  EXPECT_TRUE((Published{9.8, 1}.agrees(9.849)));
  EXPECT_FALSE((Published{9.8, 1}.agrees(9.74)));
  EXPECT_TRUE((Published{31, 0}.agrees(31.4)));
  EXPECT_FALSE((Published{31, 0}.agrees(31.6)));
}

TEST(PaperModel, TablesReproducedFromThePapersParameters) {
  const PaperFit f = fit_paper();
  // 4096 B, the stated maximum, and a few bytes below it give p = 960 and 2304.
  EXPECT_EQ(f.packet_hi, 4096U);
  EXPECT_GE(f.packet_lo, 4000U);
  // The display figures follow from about 460 MB/s, not the stated 495.
  EXPECT_GT(f.rate_lo_mbs, 459.0);
  EXPECT_LT(f.rate_hi_mbs, 462.0);
  EXPECT_LE(f.rate_lo_mbs, f.params.display_mbs);
  EXPECT_GE(f.rate_hi_mbs, f.params.display_mbs);
  // Every cell follows but table 1's latency at N = 1024 (2.6 ms more than
  // its own terms add up to).
  int disagreeing = 0;
  for (const PaperRow& r : paper_rows()) {
    const PaperTerms t = paper_terms(r.width, r.height, r.n, f.params);
    for (int c = 0; c < kPaperColumns; ++c) {
      const auto col = static_cast<PaperColumn>(c);
      const bool latency = col == PaperColumn::latency_min || col == PaperColumn::latency_max;
      const bool expected = !(r.table == 1 && r.n == 1024 && latency);
      EXPECT_EQ(r.ms[c].agrees(t.ms[c]), expected)
          << "table " << r.table << " N " << r.n << " " << column_name(col) << ": computed "
          << t.ms[c] << " published " << r.ms[c].value;
      disagreeing += r.ms[c].agrees(t.ms[c]) ? 0 : 1;
    }
  }
  EXPECT_EQ(disagreeing, 2);
  EXPECT_EQ(f.cells_agreeing, f.cells - 2);
  // At the stated 495 MB/s the display figures do not follow.
  PaperParams stated = f.params;
  stated.display_mbs = 495;
  const PaperRow& first = paper_rows()[0];
  EXPECT_FALSE(first.ms[static_cast<int>(PaperColumn::display)].agrees(
      paper_terms(first.width, first.height, first.n, stated)[PaperColumn::display]));
}

TEST(PaperModel, BadParametersAreNamed) {
  PaperParams p;
  p.packet_bytes = 0;
  EXPECT_NE(error_of([&] { paper_terms(1280, 1024, 16, p); }).find("packet size 0"),
            std::string::npos);
  EXPECT_NE(error_of([] { paper_terms(1280, 1024, 0, PaperParams{}); }).find("N = 0"),
            std::string::npos);
  PaperParams q;
  q.display_mbs = -1;
  EXPECT_NE(error_of([&] { paper_terms(1280, 1024, 16, q); }).find("display rate"),
            std::string::npos);
}

// One 256 x 256 tile, 4 packets of 64 rows, numbers chosen so that each
// term is a round figure.
struct HandCase {
  Machine m;
  Scene s;
  HandCase() {
    m.net.hop_us = 1;
    m.net.overhead_us = 0.5;
    m.net.bw_gbs = 65.536;  // a 64 KiB packet in 1 us
    m.net.cores = 0;
    m.compose_mpx = 8192;  // 16,384 px in 2 us
    m.route_ns_per_source = 10;
    m.route_ns_per_overlap = 1;
    m.acquire_gbs = 1;
    m.connect_us = 100;
    m.bootstrap_gbs = 1;
    m.handoff_us = 1;
    s.width = s.height = s.tile = 256;
    s.packet_bytes = 65536;
    s.fps = 100;  // 10 ms
    s.render_ms = 0;
  }
};

TEST(FrameModel, TermsByHand) {
  HandCase h;
  const LayoutShape sh = full_overlap_shape(4, h.s);
  EXPECT_EQ(packet_grid_rows(h.s, 4), 64);
  EXPECT_EQ(sh.chain_max, 4);
  EXPECT_EQ(sh.packets_max, 4);
  EXPECT_EQ(sh.packets_total, 16);
  EXPECT_EQ(sh.overlaps_max, 4);
  EXPECT_EQ(sh.peers_max, 2);
  const Prediction p = predict(h.m, h.s, sh);
  // dt_fill = hop 1 + transfer (0.5 + 1) + composite 2; dt_steady = max(1.5, 2).
  EXPECT_DOUBLE_EQ(p.dt_fill_us, 4.5);
  EXPECT_DOUBLE_EQ(p.dt_steady_us, 2);
  EXPECT_DOUBLE_EQ(p.compositing_us, 4 * 4.5 + 3 * 2);
  EXPECT_FALSE(p.shared_cores);
  EXPECT_DOUBLE_EQ(p.routing_us, (4 * 10 + 4 * 1) / 1e3);
  EXPECT_DOUBLE_EQ(p.acquisition_us, 65.536);  // cut-through: the first packet's 64 KiB at 1 GB/s
  EXPECT_DOUBLE_EQ(p.display_us, 1);           // cut-through: the last packet at the link's rate
  EXPECT_EQ(p.exchange, tw::barrier::choose_exchange(4, h.m.fanout, h.m.net));
  EXPECT_DOUBLE_EQ(p.exchange_us, tw::barrier::model_tree_us(4, h.m.fanout, h.m.net, 32));
  EXPECT_DOUBLE_EQ(p.barrier_us, tw::barrier::model_tree_us(4, h.m.fanout, h.m.net, 0));
  EXPECT_DOUBLE_EQ(p.latency_min_us, p.exchange_us + p.routing_us + 65.536 + 24 + 1 + p.barrier_us);
  EXPECT_DOUBLE_EQ(p.latency_max_us, p.latency_min_us + 5000);
  EXPECT_DOUBLE_EQ(p.serial_us, p.exchange_us + p.routing_us);
  EXPECT_DOUBLE_EQ(p.serial_declared_us, p.serial_us + 1);  // nothing rendered to hide it behind
  EXPECT_DOUBLE_EQ(p.serial_predicted_us, p.routing_us);
  // Footprint: a 64 KiB packet's slot is 128 KiB; 16 slots each way per peer.
  EXPECT_EQ(slot_bytes(65536), 131072U);
  EXPECT_EQ(p.qps_mesh, 3 + 3);  // the engine's 3 peers, the tree's 3 neighbours
  EXPECT_EQ(p.qps_needed, 2 + 3);
  EXPECT_DOUBLE_EQ(p.registered_mesh_bytes, 3 * 4194304.0 + 2 * 4 * 32);
  EXPECT_DOUBLE_EQ(p.registered_needed_bytes, 2 * 4194304.0 + 2 * 4 * 32);
  EXPECT_DOUBLE_EQ(p.connect_mesh_us, 3 * 100 + 4 * 3 * 0.064);
}

TEST(FrameModel, SeriesTermsAndSharedCores) {
  HandCase h;
  h.s.acquire_cut_through = h.s.display_cut_through = h.s.vsync = false;
  h.s.render_ms = 1;  // hides the serial part behind the render
  h.m.net.cores = 1;  // four ranks on one core: the work of all of them, one after another
  const Prediction p = predict(h.m, h.s, full_overlap_shape(4, h.s));
  EXPECT_DOUBLE_EQ(p.acquisition_us, 262.144);  // 256 x 256 x 4 B at 1 GB/s
  EXPECT_DOUBLE_EQ(p.display_us, 4);
  EXPECT_DOUBLE_EQ(p.sync_max_us, 0);
  EXPECT_TRUE(p.shared_cores);
  EXPECT_DOUBLE_EQ(p.compositing_us, 16 * 2.0);
  EXPECT_DOUBLE_EQ(p.serial_declared_us, 1);
  // With a wake-up per received packet (12: three stages of four receive 4 each).
  h.m.wake_us = 1;
  EXPECT_DOUBLE_EQ(predict(h.m, h.s, full_overlap_shape(4, h.s)).compositing_us, 16 * 2.0 + 12);
  h.m.wake_us = 0;
  // A measured dt stands for both fill and steady.
  h.m.net.cores = 0;
  h.m.dt_us = 3;
  EXPECT_DOUBLE_EQ(predict(h.m, h.s, full_overlap_shape(4, h.s)).compositing_us, (4 + 4 - 1) * 3.0);
  // Measured at 64 KiB with a fixed part of 1 us, a 16 KiB packet (16 rows)
  // takes 1 + 2 / 4 us.
  h.m.dt_packet_bytes = 65536;
  h.m.dt_fixed_us = 1;
  h.s.packet_bytes = 16384;
  const Prediction small = predict(h.m, h.s, full_overlap_shape(4, h.s));
  EXPECT_DOUBLE_EQ(small.dt_fill_us, 1.5);
  EXPECT_DOUBLE_EQ(small.compositing_us, (4 + 16 - 1) * 1.5);
}

TEST(FrameModel, MixedPrecisionIntermediatesWidenTheMiddleStages) {
  HandCase h;
  h.s.mixed = true;  // under, rgba8 sources, the default 0.55 LSB budget
  const double wide = double(tw::compositor::bytes_per_pixel(
      tw::compositor::choose_intermediate(h.s.op, h.s.format, 4, h.s.budget_lsb).intermediate));
  EXPECT_GT(wide, 4);  // four layers of rgba8 exceed the budget: a wider intermediate
  EXPECT_EQ(stage_bpp(h.s, 4, true), wide);
  EXPECT_EQ(stage_bpp(h.s, 4, false), 4);  // heads and the last stage: the source format
  // The widest sizes the packet grid: fewer rows a packet, more packets.
  const LayoutShape sh = full_overlap_shape(4, h.s);
  EXPECT_EQ(sh.packet_rows, static_cast<int>(65536 / (256 * wide)));
  EXPECT_EQ(sh.packets_max, 256 / sh.packet_rows);
  EXPECT_DOUBLE_EQ(sh.widest_bpp, wide);
  EXPECT_DOUBLE_EQ(sh.bytes_max, 256.0 * 256 * wide);
  // Without a budget (speed first) the source format travels throughout.
  h.s.budget_lsb = 1e300;
  EXPECT_EQ(stage_bpp(h.s, 4, true), 4);
  EXPECT_EQ(full_overlap_shape(4, h.s).packets_max, 4);
}

TEST(FrameModel, LayoutShapeByHand) {
  // Two sources on a 512 x 256 VDS of two tiles; rank 0 nearer (layer 1)
  // and in both tiles, rank 1 only in the right one; rank 2 shows it all.
  tw::routing::Layout l;
  l.vds_width = 512;
  l.vds_height = 256;
  l.sources = {{0, {0, 0, 300, 128}, 1}, {1, {260, 0, 252, 256}, 0}};
  l.displays = {{2, {0, 0, 512, 256}}};
  Scene s;
  s.tile = 256;
  s.packet_bytes = 65536;  // 64 rows
  const LayoutShape sh = shape_of(l, s);
  EXPECT_EQ(sh.ranks, 3);
  EXPECT_EQ(sh.chain_max, 2);
  EXPECT_DOUBLE_EQ(sh.chain_mean, 1.5);
  // Rank 0: 128 rows in each tile (2 + 2 packets); rank 1 sends the union
  // of its and rank 0's rows in the right tile (256: 4 packets).
  EXPECT_EQ(sh.packets_max, 4);
  EXPECT_EQ(sh.packets_total, 8);
  EXPECT_EQ(sh.image_px_max, 252 * 256);
  EXPECT_EQ(sh.peers_max, 2);         // rank 0: rank 1 and the display; likewise 1 and 2
  EXPECT_EQ(sh.overlaps_max, 1 + 2);  // the display rank routes both tiles
  EXPECT_EQ(sh.display_bytes_max, 512 * 256 * 4);
  // Left tile: rank 0's 2 packets reach the display; right tile: rank 0's
  // 2 reach rank 1, whose 4 reach the display.
  EXPECT_EQ(sh.receives_total, 2 + 2 + 4);
}

TEST(FrameModel, FullOverlapInClosedFormMatchesItsRoutes) {
  Scene s;
  s.width = 640;  // 3 x 2 tiles, the last column narrower
  s.height = 512;
  s.tile = 256;
  for (int n : {1, 2, 3, 5})
    for (bool mixed : {false, true}) {
      s.mixed = mixed;
      tw::routing::Layout l;
      l.vds_width = s.width;
      l.vds_height = s.height;
      for (int r = 0; r < n; ++r)
        l.sources.push_back({r, {0, 0, s.width, s.height}, r});
      l.displays = {{0, {0, 0, s.width, s.height}}};
      const LayoutShape a = full_overlap_shape(n, s), b = shape_of(l, s);
      EXPECT_EQ(a.chain_max, b.chain_max) << n;
      EXPECT_EQ(a.packets_max, b.packets_max) << n;
      EXPECT_EQ(a.packets_total, b.packets_total) << n;
      EXPECT_EQ(a.receives_total, b.receives_total) << n;
      EXPECT_EQ(a.overlaps_max, b.overlaps_max) << n;
      EXPECT_EQ(a.peers_max, b.peers_max) << n;
      EXPECT_EQ(a.display_bytes_max, b.display_bytes_max) << n;
      EXPECT_EQ(a.packet_rows, b.packet_rows) << n;
      EXPECT_DOUBLE_EQ(a.widest_bpp, b.widest_bpp) << n;
      EXPECT_DOUBLE_EQ(a.bytes_max, b.bytes_max) << n;
    }
}

TEST(FrameModel, BadParametersAreNamed) {
  HandCase h;
  Scene s = h.s;
  s.packet_bytes = 0;
  EXPECT_NE(error_of([&] { full_overlap_shape(4, s); }).find("packet size 0"), std::string::npos);
  EXPECT_NE(error_of([&] { full_overlap_shape(0, h.s); }).find("N = 0"), std::string::npos);
  Machine m = h.m;
  m.acquire_gbs = -2;
  EXPECT_NE(error_of([&] { predict(m, h.s, full_overlap_shape(2, h.s)); }).find("acquire_gbs"),
            std::string::npos);
  Machine k = h.m;
  k.net.bw_gbs = 0;
  EXPECT_NE(error_of([&] { check(k); }).find("link_gbs"), std::string::npos);
  Scene f = h.s;
  f.fps = 0;
  EXPECT_NE(error_of([&] { check(f); }).find("fps"), std::string::npos);
}

TEST(ModelConfig, MachineFilesAreReadStrictly) {
  Machine m = machine_preset("cluster");
  m.dt_us = 3.5;
  m.net.cores = 8;
  const Machine back = machine_from_json(machine_json(m), Machine{});
  EXPECT_EQ(back.name, m.name);
  EXPECT_DOUBLE_EQ(back.dt_us, 3.5);
  EXPECT_EQ(back.net.cores, 8);
  EXPECT_DOUBLE_EQ(back.net.bw_gbs, 25);
  EXPECT_NE(error_of([] {
              machine_from_json(Json{{"hop_usec", 1}}, Machine{});
            }).find("'hop_usec'"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              machine_from_json(Json{{"hop_us", "fast"}}, Machine{});
            }).find("hop_us"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              machine_from_json(Json{{"compose_mpx", -1}}, Machine{});
            }).find("compose_mpx"),
            std::string::npos);
  EXPECT_NE(error_of([] { machine_preset("laptop"); }).find("'laptop'"), std::string::npos);
}

TEST(ModelConfig, LayoutFilesAreReadStrictly) {
  tw::routing::Layout l;
  l.vds_width = 512;
  l.vds_height = 256;
  l.sources = {{0, {0, 0, 300, 128}, 1}, {1, {260, 0, 252, 256}, 0}};
  l.displays = {{2, {0, 0, 512, 256}}};
  const tw::routing::Layout back = layout_from_json(layout_json(l));
  ASSERT_EQ(back.sources.size(), 2U);
  EXPECT_EQ(back.sources[1].rect, l.sources[1].rect);
  EXPECT_EQ(back.sources[0].layer, 1);
  EXPECT_EQ(back.displays[0].rank, 2);
  TempDir d;
  EXPECT_NE(
      error_of([&] { read_layout(d.write("bad.json", "{\"width\": 512,")); }).find("is not JSON"),
      std::string::npos);
  EXPECT_NE(error_of([&] {
              read_layout(d.write("none.json", "{\"width\": 512, \"height\": 4}"));
            }).find("lacks a key"),
            std::string::npos);
  EXPECT_NE(
      error_of([&] {
        layout_from_json(Json::parse(
            R"({"width":64,"height":64,"sources":[{"rank":0,"x":0,"y":0,"w":8,"h":8,"z":1}]})"));
      }).find("'z'"),
      std::string::npos);
  EXPECT_NE(
      error_of([&] { layout_from_json(Json::parse(R"({"width":-64,"height":64,"sources":[]})")); }),
      "(no error)");
  EXPECT_NE(error_of([&] { read_layout((d.path / "missing.json").string()); }).find("cannot read"),
            std::string::npos);
}

TEST(ModelFit, RouterCostsFromRecordedRows) {
  TempDir d;
  // t = 10 ns a source + 0.5 ns an overlap, exactly.
  const std::string path = d.write("router.json", R"({"benchmarks":[
    {"name":"BM_RouteOneRank/sources:1000/rank:1/wall:1","real_time":10.0,"time_unit":"us","overlaps":0},
    {"name":"BM_RouteOneRank/sources:1000/rank:0/wall:1","real_time":15.0,"time_unit":"us","overlaps":10000},
    {"name":"BM_RouteOneRank/sources:4000/rank:0/wall:1","real_time":45.0,"time_unit":"us","overlaps":10000},
    {"name":"BM_RouteWholeTable/4096","real_time":900.0,"time_unit":"us"}]})");
  const RouteFit f = fit_router(path);
  EXPECT_EQ(f.rows, 3);
  EXPECT_NEAR(f.ns_per_source, 10, 1e-9);
  EXPECT_NEAR(f.ns_per_overlap, 0.5, 1e-9);
  EXPECT_NE(
      error_of([&] { fit_router(d.write("one.json", R"({"benchmarks":[]})")); }).find("needs two"),
      std::string::npos);
}

TEST(ModelFit, MachineFromRecordedReports) {
  TempDir d;
  // dt 5 us at 64 KiB (the median), 2 us at 16 KiB: 1 us of it fixed.
  d.write("latency.jsonl",
          "[0] {\"dt_us\":4.0,\"packet_bytes\":65536}\n"
          "tw-run: 2 ranks\n"
          "[0] {\"dt_us\":6.0,\"packet_bytes\":65536}\n"
          "[0] {\"dt_us\":2.0,\"packet_bytes\":16384}\n"
          "[0] {\"dt_us\":5.0,\"packet_bytes\":65536}\n");
  d.write("barrier.jsonl",
          "[0] {\"ranks\":2,\"results\":[{\"algorithm\":\"tree\",\"k\":\"2\",\"t_median_us\":9},"
          "{\"algorithm\":\"tree\",\"k\":\"4\",\"t_median_us\":0.45}]}\n");
  d.write(
      "frames.jsonl",
      "[0] {\"kernel_mpx_per_s\":900,\"copy_gbs\":12,\"setup_us\":300,\"connected_peers_max\":3}\n"
      "[0] "
      "{\"kernel_mpx_per_s\":1100,\"copy_gbs\":8,\"setup_us\":100,\"connected_peers_max\":1}\n");
  d.write("router.json", R"({"benchmarks":[
    {"name":"BM_RouteOneRank/sources:1000/rank:1/wall:1","real_time":10.0,"time_unit":"us","overlaps":0},
    {"name":"BM_RouteOneRank/sources:1000/rank:0/wall:1","real_time":15.0,"time_unit":"us","overlaps":10000}]})");
  const Machine m = fit_machine({d.path.string(), "shm", 2});
  EXPECT_DOUBLE_EQ(m.dt_us, 5.0);
  EXPECT_DOUBLE_EQ(m.dt_packet_bytes, 65536);
  EXPECT_NEAR(m.dt_fixed_us, 1.0, 1e-12);
  EXPECT_NEAR(m.net.hop_us, 0.45 - tw::barrier::model_preset("shm").overhead_us, 1e-12);
  EXPECT_DOUBLE_EQ(m.compose_mpx, 1000);
  EXPECT_DOUBLE_EQ(m.net.bw_gbs, 10);
  EXPECT_DOUBLE_EQ(m.connect_us, 100);
  EXPECT_EQ(m.net.cores, 2);
  EXPECT_NEAR(m.route_ns_per_overlap, 0.5, 1e-9);
  std::filesystem::remove(d.path / "latency.jsonl");
  EXPECT_NE(error_of([&] {
              fit_machine({d.path.string(), "shm", 2});
            }).find("latency.jsonl"),
            std::string::npos);
}

}  // namespace
