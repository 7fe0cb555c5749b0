/* The C interface end to end (tw-run -n 3 tw_test_capi): every rank hands
 * in a full-VDS layer of its own colour; rank 0's framebuffer is checked
 * pixel by pixel against a float64 `under` of the layers; the statistics
 * are read; bad arguments and a refused image give the status and a
 * message that names them, and the pipeline composites again after a
 * refused image. Exit status 0 only when every check held. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tilewire/tilewire.h"

static int failures = 0;
static int rank = -1;

#define CHECK(cond, ...)                                                        \
  do {                                                                          \
    if (!(cond)) {                                                              \
      fprintf(stderr, "test_capi: rank %d: %s:%d: ", rank, __FILE__, __LINE__); \
      fprintf(stderr, __VA_ARGS__);                                             \
      fprintf(stderr, "\n");                                                    \
      ++failures;                                                               \
    }                                                                           \
  } while (0)

enum { W = 96, H = 64 };

/* Rank r's premultiplied layer: a colour that changes along x, alpha by rank. */
static void layer_pixel(int r, int x, uint8_t out[4]) {
  const int a = 60 + 50 * r;
  out[0] = (uint8_t)(a * (x % 7) / 6);
  out[1] = (uint8_t)(a * r / 3);
  out[2] = (uint8_t)(a / 2);
  out[3] = (uint8_t)a;
}

/* A user operator from C: each channel's maximum (the built-in max again),
 * counting its calls through user_data. */
static void channel_max(const tw_span* s, void* user_data) {
  const uint8_t* d = (const uint8_t*)s->dst;
  const uint8_t* x = (const uint8_t*)s->src;
  uint8_t* o = (uint8_t*)s->out;
  for (size_t i = 0; i < 4 * s->n; ++i)
    o[i] = d[i] > x[i] ? d[i] : x[i];
  __atomic_add_fetch((long*)user_data, 1, __ATOMIC_RELAXED);
}

/* Two images a rank through tw_composite_images, composited with the C
 * operator and with the built-in max: the same frame. */
static void user_operator_and_several_images(tw_context* ctx, int size) {
  static long calls = 0;
  const tw_format formats[] = {TW_FORMAT_RGBA8};
  tw_user_operator op = {"channel_max",          formats, 1,           1,
                         TW_ORDER_FRONT_TO_BACK, 0,       channel_max, &calls};
  tw_pipeline_config cfg;
  tw_pipeline_config_init(&cfg);
  CHECK(cfg.max_images_per_rank == 1, "default max_images_per_rank %d", cfg.max_images_per_rank);
  cfg.vds_width = W;
  cfg.vds_height = H;
  cfg.tile_width = cfg.tile_height = 32;
  cfg.max_images_per_rank = 2;
  cfg.op = TW_OP_MAX;
  tw_pipeline *builtin = NULL, *user = NULL;
  CHECK(tw_pipeline_create(ctx, &cfg, &builtin) == TW_OK, "built-in max: %s", tw_last_error());
  cfg.user_operator = &op;
  CHECK(tw_pipeline_create(ctx, &cfg, &user) == TW_OK, "user max: %s", tw_last_error());
  if (builtin == NULL || user == NULL) return;
  uint8_t* px = malloc((size_t)2 * 40 * 30 * 4);
  for (int i = 0; i < 2 * 40 * 30; ++i)
    layer_pixel(rank + size * (i / (40 * 30)), i % 40, px + 4 * i);
  const tw_image images[3] = {
      {TW_FORMAT_RGBA8, 40, 30, 0, px, NULL, 5 * rank, 3 * rank, rank},
      {TW_FORMAT_RGBA8, 40, 30, 0, px + 40 * 30 * 4, NULL, 50 - 4 * rank, 30 - rank, -rank},
      {TW_FORMAT_RGBA8, 40, 30, 0, px, NULL, 0, 0, 0}}; /* one too many */
  /* Refused on every rank before anything is exchanged. */
  CHECK(tw_composite_images(user, images, 3, 30.0) == TW_ERROR_CONFIG, "3 images accepted");
  CHECK(strstr(tw_last_error(), "max_images_per_rank 2") != NULL, "message '%s'", tw_last_error());
  CHECK(tw_composite_images(builtin, images, 2, 30.0) == TW_OK, "built-in: %s", tw_last_error());
  CHECK(tw_composite_images(user, images, 2, 30.0) == TW_OK, "user: %s", tw_last_error());
  tw_framebuffer a, b;
  CHECK(tw_framebuffer_get(builtin, &a) == TW_OK && tw_framebuffer_get(user, &b) == TW_OK,
        "tw_framebuffer_get");
  if (rank == 0) {
    CHECK(
        a.color != NULL && b.color != NULL && memcmp(a.color, b.color, (size_t)a.h * a.stride) == 0,
        "the C operator's frame differs from the built-in max's");
    CHECK(calls > 0, "the C kernel was never called");
  }
  free(px);
  CHECK(tw_context_barrier(ctx) == TW_OK, "barrier: %s", tw_last_error());
  tw_pipeline_destroy(user);
  tw_pipeline_destroy(builtin);
  /* Refused before any collective: a user operator without a name. */
  op.name = NULL;
  tw_pipeline* none = NULL;
  CHECK(tw_pipeline_create(ctx, &cfg, &none) == TW_ERROR_ARGUMENT && none == NULL,
        "a nameless operator was accepted");
}

/* The common misuse gets a status, not a crash: a context closed before its
 * pipeline stays alive for it, and a handle
 * used after it was destroyed or closed, or closed twice, is refused.
 * Ends with ctx closed. */
static void misuse_is_refused(tw_context* ctx) {
  tw_pipeline_config cfg;
  tw_pipeline_config_init(&cfg);
  cfg.vds_width = 64;
  cfg.vds_height = 64;
  cfg.tile_width = 64;
  cfg.tile_height = 64;
  tw_display d = {0, 0, 0, 64, 64};
  cfg.displays = &d;
  cfg.display_count = 1;
  tw_pipeline* p = NULL;
  CHECK(tw_pipeline_create(ctx, &cfg, &p) == TW_OK, "misuse pipeline: %s", tw_last_error());
  /* Every rank has made its pipeline before any destroys it. */
  CHECK(tw_context_barrier(ctx) == TW_OK, "barrier: %s", tw_last_error());
  CHECK(tw_context_close(ctx) == TW_OK, "close with a pipeline alive: %s", tw_last_error());
  CHECK(tw_context_close(ctx) == TW_ERROR_ARGUMENT, "a context closed twice was accepted");
  CHECK(strstr(tw_last_error(), "closed twice") != NULL, "message '%s'", tw_last_error());
  CHECK(tw_context_barrier(ctx) == TW_ERROR_ARGUMENT, "barrier on a closed context accepted");
  tw_pipeline* q = NULL;
  CHECK(tw_pipeline_create(ctx, &cfg, &q) == TW_ERROR_ARGUMENT && q == NULL,
        "a pipeline made on a closed context");
  uint8_t px[4 * 16 * 16];
  memset(px, 0x40, sizeof(px));
  tw_image img = {TW_FORMAT_RGBA8, 16, 16, 0, px, NULL, 8 * rank, 8 * rank, rank};
  /* The pipeline still holds the closed context: destroying it frees both
   * (the sanitizer builds see a double free or a leak here). */
  CHECK(tw_pipeline_destroy(p) == TW_OK, "destroy: %s", tw_last_error());
  CHECK(tw_pipeline_destroy(p) == TW_ERROR_ARGUMENT, "a pipeline destroyed twice was accepted");
  CHECK(tw_composite(p, &img, 30.0) == TW_ERROR_ARGUMENT, "composite after destroy accepted");
  CHECK(strstr(tw_last_error(), "not a live pipeline") != NULL, "message '%s'", tw_last_error());
  tw_frame_stats st;
  CHECK(tw_frame_stats_get(p, &st) == TW_ERROR_ARGUMENT, "stats after destroy accepted");
}

int main(void) {
  tw_context* ctx = NULL;
  tw_status s = tw_context_open(NULL, &ctx);
  if (s != TW_OK) {
    fprintf(stderr, "test_capi: tw_context_open: %s: %s\n", tw_status_name(s), tw_last_error());
    return 1;
  }
  rank = tw_context_rank(ctx);
  const int size = tw_context_size(ctx);
  CHECK(size >= 2, "run under tw-run -n 2 or more (size %d)", size);

  /* Arguments the C layer refuses, with a message naming them. */
  CHECK(tw_context_open(NULL, NULL) == TW_ERROR_ARGUMENT, "NULL out accepted");
  CHECK(strstr(tw_last_error(), "out is NULL") != NULL, "message '%s'", tw_last_error());
  CHECK(tw_composite(NULL, NULL, 1.0) == TW_ERROR_ARGUMENT, "NULL pipeline accepted");
  CHECK(strstr(tw_last_error(), "NULL") != NULL, "message '%s'", tw_last_error());
  tw_pipeline_config cfg;
  tw_pipeline_config_init(&cfg);
  CHECK(cfg.tile_width == 256 && cfg.op == TW_OP_UNDER && fabs(cfg.error_budget_lsb - 0.55) < 1e-12,
        "defaults");
  tw_pipeline* p = NULL;
  cfg.op = (tw_operator)42;
  CHECK(tw_pipeline_create(ctx, &cfg, &p) == TW_ERROR_ARGUMENT && p == NULL,
        "operator 42 accepted");
  CHECK(strstr(tw_last_error(), "operator 42") != NULL, "message '%s'", tw_last_error());
  /* A VDS of 0x0: refused by the library on every rank alike. */
  tw_pipeline_config_init(&cfg);
  s = tw_pipeline_create(ctx, &cfg, &p);
  CHECK(s == TW_ERROR_CONFIG && p == NULL, "a 0x0 VDS gave %s", tw_status_name(s));
  CHECK(strlen(tw_last_error()) > 0, "no message for a 0x0 VDS");

  cfg.vds_width = W;
  cfg.vds_height = H;
  cfg.tile_width = cfg.tile_height = 32;
  s = tw_pipeline_create(ctx, &cfg, &p);
  CHECK(s == TW_OK, "tw_pipeline_create: %s", tw_last_error());
  if (s != TW_OK) return 1;
  CHECK(strlen(tw_last_error()) == 0, "a success left a message");

  uint8_t* rgba = malloc((size_t)W * H * 4);
  if (rgba == NULL) return 1;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      layer_pixel(rank, x, rgba + ((size_t)y * W + (size_t)x) * 4);
  tw_image img;
  memset(&img, 0, sizeof img);
  img.format = TW_FORMAT_RGBA16; /* not the pipeline's format: refused on every rank */
  img.width = W;
  img.height = H;
  img.color = rgba;
  img.layer = rank;
  s = tw_composite(p, &img, 30.0);
  CHECK(s == TW_ERROR_CONFIG, "an rgba16 image in an rgba8 pipeline gave %s", tw_status_name(s));
  CHECK(strstr(tw_last_error(), "rgba16") != NULL, "message '%s' does not name rgba16",
        tw_last_error());

  img.format = TW_FORMAT_RGBA8;
  for (int frame = 0; frame < 2; ++frame) {
    s = tw_composite(p, &img, 30.0);
    CHECK(s == TW_OK, "frame %d: %s: %s", frame, tw_status_name(s), tw_last_error());
  }
  tw_framebuffer fb;
  CHECK(tw_framebuffer_get(p, &fb) == TW_OK, "tw_framebuffer_get");
  tw_frame_stats st;
  CHECK(tw_frame_stats_get(p, &st) == TW_OK, "tw_frame_stats_get");
  CHECK(st.frame >= 1 && st.total_ms > 0, "stats: frame %u total %.3f ms", st.frame, st.total_ms);
  /* Peers connect as routes need them: every rank's image covers the VDS, so
     each one's chain neighbours (one or two of them), never more than the others. */
  CHECK(st.connected_peers >= 1 && st.connected_peers <= (uint32_t)(size - 1) &&
            st.connected_peers <= 2,
        "connected peers %u", st.connected_peers);
  if (rank != 0) {
    CHECK(fb.color == NULL, "rank %d has a framebuffer", rank);
  } else {
    CHECK(fb.color != NULL && fb.w == W && fb.h == H && fb.stride == (size_t)W * 4,
          "framebuffer %dx%d stride %zu", fb.w, fb.h, fb.stride);
    CHECK(st.bytes_received > 0, "rank 0 received nothing");
    /* float64 under, nearest layer first (the largest). */
    double worst = 0;
    for (int y = 0; fb.color != NULL && y < H; ++y)
      for (int x = 0; x < W; ++x) {
        double acc[4] = {0, 0, 0, 0};
        for (int r = size - 1; r >= 0; --r) {
          uint8_t px[4];
          layer_pixel(r, x, px);
          const double t = 1 - acc[3];
          for (int c = 0; c < 4; ++c)
            acc[c] += t * px[c] / 255.0;
        }
        const uint8_t* got = (const uint8_t*)fb.color + (size_t)y * fb.stride + (size_t)x * 4;
        for (int c = 0; c < 4; ++c) {
          const double e = fabs(got[c] - acc[c] * 255.0);
          if (e > worst) worst = e;
        }
      }
    CHECK(worst <= st.error_bound_lsb + 1e-9 && worst < 1.0,
          "worst error %.4f LSB against float64 (bound %.4f)", worst, st.error_bound_lsb);
    printf(
        "test_capi: %d ranks, %dx%d composited through the C interface, worst error %.4f LSB "
        "(bound %.4f)\n",
        size, W, H, worst, st.error_bound_lsb);
  }
  free(rgba);
  CHECK(tw_context_barrier(ctx) == TW_OK, "barrier: %s", tw_last_error());
  tw_pipeline_destroy(p);
  user_operator_and_several_images(ctx, size);
  /* Values no pipeline can use are refused on every rank, naming them. */
  {
    tw_pipeline_config bad;
    tw_pipeline_config_init(&bad);
    bad.vds_width = bad.vds_height = 64;
    bad.tile_width = bad.tile_height = 64;
    bad.packet_bytes = SIZE_MAX;
    tw_pipeline* none = NULL;
    CHECK(tw_pipeline_create(ctx, &bad, &none) != TW_OK && none == NULL, "packet_bytes SIZE_MAX");
    CHECK(strstr(tw_last_error(), "packet_bytes") != NULL, "message '%s'", tw_last_error());
    tw_pipeline_config_init(&bad);
    bad.vds_width = bad.vds_height = 64;
    bad.tile_width = bad.tile_height = 64;
    bad.error_budget_lsb = NAN;
    CHECK(tw_pipeline_create(ctx, &bad, &none) != TW_OK && none == NULL, "error_budget_lsb NAN");
    CHECK(strstr(tw_last_error(), "error_budget_lsb") != NULL, "message '%s'", tw_last_error());
  }
  misuse_is_refused(ctx);
  CHECK(tw_pipeline_destroy(NULL) == TW_OK && tw_context_close(NULL) == TW_OK, "NULL refused");
  if (failures > 0) fprintf(stderr, "test_capi: rank %d: %d checks failed\n", rank, failures);
  return failures > 0 ? 1 : 0;
}
