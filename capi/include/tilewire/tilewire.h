/* tilewire.h: the C interface of tilewire (C99), for renderers written in
 * C, Fortran (through ISO_C_BINDING) or Python (ctypes). It wraps the frame
 * API (tilewire/pipeline/pipeline.hpp) behind opaque handles: no exception
 * crosses it, every call returns a tw_status and, when it fails,
 * tw_last_error() says why in words that name the thing at fault.
 *
 *   tw_context* ctx;   tw_pipeline* p;
 *   tw_context_open(NULL, &ctx);                 // rank, size, root from the launcher
 *   tw_pipeline_config cfg;
 *   tw_pipeline_config_init(&cfg);
 *   cfg.vds_width = cfg.vds_height = 512;
 *   tw_pipeline_create(ctx, &cfg, &p);          // collective, once
 *   for (;;) {
 *     render(&image);
 *     tw_composite(p, &image, 30.0);            // collective
 *     tw_framebuffer fb;
 *     tw_framebuffer_get(p, &fb);               // fb.color: NULL on a rank without a display
 *   }
 *   tw_pipeline_destroy(p);                     // after a tw_context_barrier()
 *   tw_context_close(ctx);
 *
 * Handles are not thread-safe: one thread uses a pipeline at a time.
 * Library: libtilewire_c.so (CMake: tilewire::c). */
#ifndef TILEWIRE_TILEWIRE_H
#define TILEWIRE_TILEWIRE_H

#include <stddef.h>
#include <stdint.h>

#if defined(__GNUC__)
#define TW_API __attribute__((visibility("default")))
#else
#define TW_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* NOLINTBEGIN(modernize-use-using): C99 names its types with typedef. */
typedef enum tw_status {
  TW_OK = 0,
  TW_ERROR_ARGUMENT = 1,  /* a null handle or pointer, an unknown enum value */
  TW_ERROR_CONFIG = 2,    /* a configuration or image the library refused (named) */
  TW_ERROR_TRANSPORT = 3, /* a device, the bootstrap or a connection failed */
  TW_ERROR_PEER_LOST = 4, /* a rank died or left: the message names it */
  TW_ERROR_DEADLINE = 5,  /* the call's deadline passed (the rank waited for is named) */
  TW_ERROR_NO_MEMORY = 6,
  TW_ERROR_INTERNAL = 7
} tw_status;

/* The message of this thread's last failed call (empty after a success);
 * valid until this thread's next call into the library. */
TW_API const char* tw_last_error(void);
/* "ok", "invalid argument", ...: the status in words. */
TW_API const char* tw_status_name(tw_status status);

typedef enum tw_operator {
  TW_OP_UNDER = 0, /* front to back: a larger layer is nearer */
  TW_OP_OVER = 1,  /* back to front */
  TW_OP_DEPTH = 2, /* nearest depth wins (images carry a float depth plane) */
  TW_OP_MAX = 3,   /* per-channel maximum (maximum intensity projection) */
  TW_OP_ADD = 4    /* per-channel sum, saturating */
} tw_operator;

typedef enum tw_format {
  TW_FORMAT_RGBA8 = 0,  /* 4 x uint8, premultiplied */
  TW_FORMAT_RGBA16 = 1, /* 4 x uint16, premultiplied */
  TW_FORMAT_RGBA32F = 2 /* 4 x float, premultiplied */
} tw_format;

/* ---- Context: this process's rank in the job and its transport ---- */

typedef struct tw_context tw_context;

/* Collective over the job's ranks. Rank, size and the bootstrap root come
 * from tw-run, mpirun, PMI or srun's variables and TW_ROOT; `transport` is
 * a device URI ("shm", "ibverbs:mlx5_0", "auto"), NULL for TW_TRANSPORT or
 * "auto". */
TW_API tw_status tw_context_open(const char* transport, tw_context** out);
TW_API int tw_context_rank(const tw_context* ctx);
TW_API int tw_context_size(const tw_context* ctx);
/* The transport in words, e.g. "shm (memfd arena ...)"; owned by ctx. */
TW_API const char* tw_context_describe(const tw_context* ctx);
/* Collective: every rank waits for all (e.g. before tw_pipeline_destroy),
 * within the bootstrap's deadline (TW_BOOTSTRAP_TIMEOUT_MS, 60 s). */
TW_API tw_status tw_context_barrier(tw_context* ctx);
/* NULL is fine. Its pipelines keep it alive: closed before them, it is
 * freed with the last one. A handle closed already (or never opened)
 * returns TW_ERROR_ARGUMENT. */
TW_API tw_status tw_context_close(tw_context* ctx);

/* ---- Pipeline: one compositing configuration on the VDS ---- */

typedef struct tw_display {
  int32_t rank;       /* the rank that owns this display's framebuffer */
  int32_t x, y, w, h; /* the part of the VDS it shows */
} tw_display;

/* A user-defined operator (README, "Custom operators"). The kernel composites
 * one span, out = op(dst, src): n pixels of `format`, dst the partial
 * composite from upstream (background at a tile's head), src this rank's own;
 * out aliases neither; the depth planes are set when the operator uses depth.
 * It runs on the pipeline's threads, several spans at once: thread-safe, and
 * it must return (no longjmp out of it). A background source pixel (zero
 * colour, depth +inf) must change nothing: op(x, background) == x. */
typedef struct tw_span {
  tw_format format;
  void* out;
  float* out_depth;
  const void* dst;
  const float* dst_depth;
  const void* src;
  const float* src_depth;
  size_t n;
} tw_span;
typedef void (*tw_span_kernel)(const tw_span* span, void* user_data);

typedef enum tw_order {
  TW_ORDER_FRONT_TO_BACK = 0, /* dst is in front of src */
  TW_ORDER_BACK_TO_FRONT = 1  /* dst is behind src */
} tw_order;

typedef struct tw_user_operator {
  const char* name;         /* every rank registers the same (1-47 printable characters) */
  const tw_format* formats; /* those the kernel accepts */
  int32_t format_count;
  int commutative; /* nonzero: chains run in rank order, `order` unused */
  tw_order order;
  int uses_depth; /* nonzero: depth planes travel and reach the kernel */
  tw_span_kernel kernel;
  void* user_data; /* passed to every call; must outlive the pipeline */
} tw_user_operator;

/* A negative budget (or TW_SPEED_FIRST) keeps `format` throughout. */
#define TW_SPEED_FIRST (-1.0)

typedef struct tw_pipeline_config {
  int32_t vds_width, vds_height;   /* the Virtual Display Surface */
  int32_t tile_width, tile_height; /* default 256 x 256 */
  tw_operator op;                  /* default TW_OP_UNDER */
  tw_format format;                /* the images' and displays' format, default RGBA8 */
  double error_budget_lsb;         /* default 0.55 (8-bit LSB against float64) */
  const tw_display* displays;      /* copied; NULL: rank 0 shows the whole VDS */
  int32_t display_count;
  size_t packet_bytes; /* 0: TW_PACKET_BYTES, else 64 KiB */
  /* Set: composite with it instead of `op` (copied at tw_pipeline_create). */
  const tw_user_operator* user_operator;
  int32_t max_images_per_rank; /* images a rank may hand in a frame, default 1 */
} tw_pipeline_config;

/* The defaults above (sizes 0: set the VDS). */
TW_API void tw_pipeline_config_init(tw_pipeline_config* cfg);

typedef struct tw_pipeline tw_pipeline;

/* Collective over the context's ranks, every rank with the same config. */
TW_API tw_status tw_pipeline_create(tw_context* ctx, const tw_pipeline_config* cfg,
                                    tw_pipeline** out);
/* Destroy once every rank's last tw_composite has returned (a
 * tw_context_barrier), else a rank still in that frame sees this one lost. */
/* NULL is fine; destroyed twice: TW_ERROR_ARGUMENT. Every call taking a
 * pipeline or context refuses one that was destroyed, closed or never
 * returned by this library with TW_ERROR_ARGUMENT. What cannot be checked:
 * a freed handle whose address a later handle happens to reuse is taken
 * as that later handle. */
TW_API tw_status tw_pipeline_destroy(tw_pipeline* p);

/* A rendered, premultiplied image placed on the VDS at (x, y, layer); read
 * during the call only. */
typedef struct tw_image {
  tw_format format;
  int32_t width, height;
  size_t stride;      /* bytes between rows; 0: packed */
  const void* color;  /* height rows of width pixels; NULL with width 0: no pixels */
  const float* depth; /* width * height, TW_OP_DEPTH only */
  int32_t x, y;       /* the upper-left corner on the VDS */
  int32_t layer;      /* stacking height: larger is nearer the viewer */
} tw_image;

/* Collective: composites one frame. */
TW_API tw_status tw_composite(tw_pipeline* p, const tw_image* image, double timeout_seconds);
/* The same with `count` images of this rank (0 .. max_images_per_rank), each
 * with its own place and layer (several blocks of a volume). */
TW_API tw_status tw_composite_images(tw_pipeline* p, const tw_image* images, int32_t count,
                                     double timeout_seconds);

/* This rank's display after the last tw_composite: color is NULL on a rank
 * that shows none. The pixels stay valid until the next tw_composite. */
typedef struct tw_framebuffer {
  tw_format format;
  int32_t display;    /* index in the config's displays */
  int32_t x, y, w, h; /* the display's part of the VDS */
  size_t stride;      /* bytes between rows */
  const void* color;
  const float* depth; /* TW_OP_DEPTH only */
} tw_framebuffer;
TW_API tw_status tw_framebuffer_get(const tw_pipeline* p, tw_framebuffer* out);

/* What the last frame cost on this rank. */
typedef struct tw_frame_stats {
  uint32_t frame;
  double total_ms, exchange_ms, route_ms, composite_ms, display_ms;
  uint32_t stages, display_tiles;
  uint64_t packets_sent, bytes_sent, bytes_received, pixels_composited;
  tw_format intermediate; /* the partial composites' format (mixed precision) */
  double error_bound_lsb; /* the frame's bound against float64, 8-bit LSB */
  uint32_t connected_peers, queue_pairs;
  uint64_t registered_bytes;
} tw_frame_stats;
TW_API tw_status tw_frame_stats_get(const tw_pipeline* p, tw_frame_stats* out);
/* NOLINTEND(modernize-use-using) */

#ifdef __cplusplus
}
#endif

#endif /* TILEWIRE_TILEWIRE_H */
