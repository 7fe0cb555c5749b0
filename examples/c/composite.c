/* composite: the C interface in its smallest form (README, "Use from C").
 * Every rank renders a translucent square at its own place on a 256x256
 * VDS; rank 0 gets the composite and prints its centre pixel.
 *   tw-run -n 4 examples/c/composite_c */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "tilewire/tilewire.h"

static int check(tw_status s, const char* what) {
  if (s == TW_OK) return 0;
  fprintf(stderr, "composite_c: %s: %s: %s\n", what, tw_status_name(s), tw_last_error());
  return 1;
}

int main(void) {
  tw_context* ctx = NULL;
  if (check(tw_context_open(NULL, &ctx), "tw_context_open")) return 1;
  const int rank = tw_context_rank(ctx);

  tw_pipeline_config cfg;
  tw_pipeline_config_init(&cfg); /* under, RGBA8, rank 0 shows the VDS */
  cfg.vds_width = cfg.vds_height = 256;
  tw_pipeline* pipe = NULL;
  if (check(tw_pipeline_create(ctx, &cfg, &pipe), "tw_pipeline_create")) {
    tw_context_close(ctx);
    return 1;
  }

  /* Render: a 128x128 square, premultiplied, alpha 160. */
  enum { side = 128 };
  uint8_t* rgba = malloc((size_t)side * side * 4);
  if (rgba == NULL) return 1;
  for (size_t i = 0; i < (size_t)side * side; ++i) {
    rgba[4 * i + 0] = (uint8_t)(rank & 1 ? 160 : 32);
    rgba[4 * i + 1] = (uint8_t)(rank & 2 ? 160 : 32);
    rgba[4 * i + 2] = 96;
    rgba[4 * i + 3] = 160;
  }
  tw_image img = {0};
  img.format = TW_FORMAT_RGBA8;
  img.width = img.height = side;
  img.color = rgba;
  img.x = 16 + 24 * rank; /* overlapping squares along the diagonal */
  img.y = 16 + 24 * rank;
  img.layer = rank; /* a larger layer is nearer the viewer */

  int failed = check(tw_composite(pipe, &img, 30.0), "tw_composite");
  if (!failed) {
    tw_framebuffer fb;
    tw_framebuffer_get(pipe, &fb);
    tw_frame_stats st;
    tw_frame_stats_get(pipe, &st);
    if (fb.color != NULL) {
      const uint8_t* c =
          (const uint8_t*)fb.color + (size_t)(fb.h / 2) * fb.stride + (size_t)(fb.w / 2) * 4;
      printf(
          "composite_c: %d ranks composited on %s into %dx%d; centre pixel (%u, %u, %u, %u); "
          "frame %.3f ms\n",
          tw_context_size(ctx), tw_context_describe(ctx), fb.w, fb.h, c[0], c[1], c[2], c[3],
          st.total_ms);
    }
  }
  free(rgba);
  /* Every rank's last composite has returned before any pipeline goes. */
  failed |= check(tw_context_barrier(ctx), "tw_context_barrier");
  tw_pipeline_destroy(pipe);
  tw_context_close(ctx);
  return failed;
}
