// mpi_composite: tilewire inside an MPI program (README, "Use from an MPI
// program"). The job splits MPI_COMM_WORLD into two halves and each half
// composites its own frame through a Bootstrap over its sub-communicator;
// then the whole world composites one. No TW_* variable is needed. Each
// composite's centre pixel is checked against the float64 `under` of the
// layers; exit status 1 on a mismatch.
//   mpirun -np 4 examples/mpi_composite
#include <mpi.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "tilewire/mpi/bootstrap.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace {

// One frame over `comm`: every rank a full-VDS layer of alpha 100, red by
// rank; returns false when the display's centre pixel is off by an LSB.
bool composite_over(MPI_Comm comm, const char* name) {
  using namespace tw;
  auto boot = mpi::bootstrap(comm);
  auto device = verbs::Device::open("", mpi::device_options(*boot));
  pipeline::PipelineConfig pc;
  pc.vds_width = pc.vds_height = 128;
  pc.tile_width = pc.tile_height = 64;
  bool ok = true;
  {
    pipeline::Pipeline pipe(*device, *boot, pc);
    const int me = boot->rank(), n = boot->size();
    const auto red = [](int r) { return static_cast<std::uint8_t>(20 + 30 * r); };
    std::vector<std::uint8_t> rgba(128 * 128 * 4);
    for (std::size_t i = 0; i < 128 * 128; ++i) {
      rgba[4 * i] = red(me);
      rgba[4 * i + 3] = 100;
    }
    pipeline::SourceImage img;
    img.width = img.height = 128;
    img.color = rgba.data();
    img.layer = me;
    const pipeline::Framebuffer* fb =
        pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
    if (fb != nullptr) {
      double r = 0, a = 0;  // float64 under, nearest (largest layer) first
      for (int k = n - 1; k >= 0; --k) {
        r += (1 - a) * red(k) / 255.0;
        a += (1 - a) * 100 / 255.0;
      }
      const auto* c = reinterpret_cast<const std::uint8_t*>(fb->color.data()) + (64 * 128 + 64) * 4;
      ok = std::abs(c[0] - r * 255) < 1 && std::abs(c[3] - a * 255) < 1;
      std::printf(
          "mpi_composite: %s: %d ranks composited on %s; centre (%u, %u, %u, %u), "
          "expected red %.2f alpha %.2f: %s\n",
          name, n, device->describe().c_str(), c[0], c[1], c[2], c[3], r * 255, a * 255,
          ok ? "ok" : "WRONG");
    }
    boot->barrier();  // every rank's frame is done before any pipeline goes
  }
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int world = 0, size = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &world);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int failed = 0;
  try {
    MPI_Comm half = MPI_COMM_NULL;
    MPI_Comm_split(MPI_COMM_WORLD, world % 2, world, &half);
    const bool a = composite_over(half, world % 2 == 0 ? "even ranks" : "odd ranks");
    MPI_Comm_free(&half);
    const bool b = composite_over(MPI_COMM_WORLD, "all ranks");
    failed = a && b ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mpi_composite: rank %d: %s\n", world, e.what());
    failed = 1;
  }
  int any = 0;
  MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  MPI_Finalize();
  return any;
}
