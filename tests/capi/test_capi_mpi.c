/* The C interface over MPI communicators (mpirun -np 4 tw_test_capi_mpi):
 * a context on each half of MPI_COMM_WORLD and one on the world; each
 * composites a frame of full-VDS layers and its display checks the centre
 * pixel against a float64 `under`. Exit status 0 only when all held. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "tilewire/tilewire_mpi.h"

enum { S = 64 };

static int frame_over(MPI_Comm comm) {
  tw_context* ctx = NULL;
  tw_status s = tw_context_open_mpi(comm, NULL, &ctx);
  if (s != TW_OK) {
    fprintf(stderr, "test_capi_mpi: tw_context_open_mpi: %s\n", tw_last_error());
    return 1;
  }
  const int rank = tw_context_rank(ctx), size = tw_context_size(ctx);
  tw_pipeline_config cfg;
  tw_pipeline_config_init(&cfg);
  cfg.vds_width = cfg.vds_height = S;
  cfg.tile_width = cfg.tile_height = 32;
  tw_pipeline* p = NULL;
  int failed = 0;
  if (tw_pipeline_create(ctx, &cfg, &p) != TW_OK) {
    fprintf(stderr, "test_capi_mpi: tw_pipeline_create: %s\n", tw_last_error());
    tw_context_close(ctx);
    return 1;
  }
  uint8_t* rgba = calloc((size_t)S * S, 4);
  for (size_t i = 0; i < (size_t)S * S; ++i) {
    rgba[4 * i + 1] = (uint8_t)(30 * rank + 10);
    rgba[4 * i + 3] = 90;
  }
  tw_image img = {0};
  img.format = TW_FORMAT_RGBA8;
  img.width = img.height = S;
  img.color = rgba;
  img.layer = rank;
  if (tw_composite(p, &img, 60.0) != TW_OK) {
    fprintf(stderr, "test_capi_mpi: tw_composite: %s\n", tw_last_error());
    failed = 1;
  }
  tw_framebuffer fb;
  tw_framebuffer_get(p, &fb);
  if (!failed && fb.color != NULL) {
    double g = 0, a = 0;
    for (int r = size - 1; r >= 0; --r) {
      g += (1 - a) * (30 * r + 10) / 255.0;
      a += (1 - a) * 90 / 255.0;
    }
    const uint8_t* c = (const uint8_t*)fb.color + (size_t)(S / 2) * fb.stride + (size_t)(S / 2) * 4;
    failed = fabs(c[1] - g * 255) >= 1 || fabs(c[3] - a * 255) >= 1;
    printf(
        "test_capi_mpi: %d ranks composited through tw_context_open_mpi: (%u, %u, %u, %u), "
        "expected green %.2f alpha %.2f: %s\n",
        size, c[0], c[1], c[2], c[3], g * 255, a * 255, failed ? "WRONG" : "ok");
  }
  free(rgba);
  if (tw_context_barrier(ctx) != TW_OK) failed = 1;
  tw_pipeline_destroy(p);
  tw_context_close(ctx);
  return failed;
}

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int world = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &world);
  MPI_Comm half;
  MPI_Comm_split(MPI_COMM_WORLD, world % 2, world, &half);
  int failed = frame_over(half);
  MPI_Comm_free(&half);
  failed |= frame_over(MPI_COMM_WORLD);
  int any = 0;
  MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  MPI_Finalize();
  return any;
}
