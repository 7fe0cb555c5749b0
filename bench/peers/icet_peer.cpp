// icet_peer: IceT 2.2 on the images tw-pipeline composites, for an
// interleaved side-by-side (bench/icet_side_by_side.sh). Optional: built only
// when CMake finds IceT (-DIceT_DIR=...; IceT is not packaged in Debian, and
// the project never downloads it). Full overlap: every rank's translucent
// RGBA8 image (the same pixels as tw-pipeline's, model/src/scene_layouts.cpp)
// covers the one display on rank 0, ordered blend front to back (larger rank
// nearer, as tw-pipeline's layers).
//   mpirun -np 4 build/default/bench/icet_peer -W 1280 -H 1024 -n 100 --strategy automatic
#include <IceT.h>
#include <IceTMPI.h>
#include <fmt/core.h>
#include <mpi.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "report.hpp"
#include "tilewire/model/scene_layouts.hpp"

// IceT.h is C: its enum macros are C casts, expanded in this file.
#pragma GCC diagnostic ignored "-Wold-style-cast"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  CLI::App app{"icet_peer: IceT 2.2 full-overlap ordered blend, the images of tw-pipeline"};
  int width = 1280, height = 1024, frames = 100, warmup = 5;
  std::string strategy = "automatic";
  app.add_option("-W,--width", width, "image width")->capture_default_str();
  app.add_option("-H,--height", height, "image height")->capture_default_str();
  app.add_option("-n,--frames", frames, "measured frames")->capture_default_str();
  app.add_option("--strategy", strategy, "single-image strategy: automatic, bswap, radixk, tree")
      ->check(CLI::IsMember({"automatic", "bswap", "radixk", "tree"}))
      ->capture_default_str();
  bool json = false;
  app.add_flag("--json", json, "print the report as JSON");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    MPI_Finalize();
    return rc;
  }
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  IceTCommunicator comm = icetCreateMPICommunicator(MPI_COMM_WORLD);
  IceTContext context = icetCreateContext(comm);
  icetResetTiles();
  icetAddTile(0, 0, width, height, 0);
  icetStrategy(ICET_STRATEGY_SEQUENTIAL);  // one tile
  icetSingleImageStrategy(strategy == "bswap"    ? ICET_SINGLE_IMAGE_STRATEGY_BSWAP
                          : strategy == "radixk" ? ICET_SINGLE_IMAGE_STRATEGY_RADIXK
                          : strategy == "tree"   ? ICET_SINGLE_IMAGE_STRATEGY_TREE
                                                 : ICET_SINGLE_IMAGE_STRATEGY_AUTOMATIC);
  icetSetColorFormat(ICET_IMAGE_COLOR_RGBA_UBYTE);
  icetSetDepthFormat(ICET_IMAGE_DEPTH_NONE);
  icetCompositeMode(ICET_COMPOSITE_MODE_BLEND);
  icetEnable(ICET_ORDERED_COMPOSITE);
  std::vector<IceTInt> order(static_cast<std::size_t>(size));
  for (int i = 0; i < size; ++i)
    order[static_cast<std::size_t>(i)] = size - 1 - i;  // front (largest layer) first
  icetCompositeOrder(order.data());
  const std::vector<std::uint8_t> pixels =
      tw::model::scene_pixels(rank, width, height, false).color;
  const IceTDouble identity[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const IceTFloat background[4] = {0, 0, 0, 0};
  std::vector<double> us;
  IceTImage result = icetImageNull();
  for (int f = 0; f < warmup + frames; ++f) {
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    result = icetCompositeImage(pixels.data(), nullptr, nullptr, identity, identity, background);
    const double t1 = MPI_Wtime();
    if (f >= warmup) us.push_back((t1 - t0) * 1e6);
  }
  if (rank == 0) {
    // That IceT composited what tilewire does: its frame against a float64
    // composite of every rank's image, front (largest rank) to back.
    std::vector<std::vector<std::uint8_t>> all;
    for (int r = 0; r < size; ++r)
      all.push_back(tw::model::scene_pixels(r, width, height, false).color);
    const IceTUByte* got = icetImageGetColorcub(result);
    double worst = 0;
    for (std::size_t i = 0; i < all[0].size(); i += 4) {
      double acc[4] = {0, 0, 0, 0};
      for (int r = size - 1; r >= 0; --r) {
        const double behind = 1 - acc[3];
        for (int c = 0; c < 4; ++c)
          acc[c] +=
              behind * all[static_cast<std::size_t>(r)][i + static_cast<std::size_t>(c)] / 255.0;
      }
      for (int c = 0; c < 4; ++c)
        worst = std::max(worst, std::abs(got[i + static_cast<std::size_t>(c)] - 255.0 * acc[c]));
    }
    const tw::bench::Stats t = tw::bench::summarize(us);
    if (json) {
      fmt::print("{}\n", tw::bench::Json{{"program", "icet_peer"},
                                         {"ranks", size},
                                         {"width", width},
                                         {"height", height},
                                         {"strategy", strategy},
                                         {"frames", frames},
                                         {"frame_us_min", t.min},
                                         {"frame_us_median", t.median},
                                         {"frame_us_p99", t.p99},
                                         {"max_error_lsb", worst},
                                         {"host", tw::bench::host_line()}}
                             .dump());
    } else {
      fmt::print("icet_peer: {} ranks | IceT {} over MPI | {}\n", size, ICET_VERSION,
                 tw::bench::host_line());
      fmt::print("  full-overlap {}x{} rgba8 ordered blend, single-image strategy {}, {} frames\n",
                 width, height, strategy, frames);
      fmt::print("  frame time (rank 0): min {:.1f} us, median {:.1f} us, p99 {:.1f} us\n", t.min,
                 t.median, t.p99);
      fmt::print("  max error against float64: {:.4f} LSB\n", worst);
    }
  }
  icetDestroyContext(context);
  icetDestroyMPICommunicator(comm);
  MPI_Finalize();
  return 0;
}
