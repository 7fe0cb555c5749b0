#!/usr/bin/env python3
"""composite.py: tilewire's C interface from Python through ctypes and numpy
(README, "Use from Python"); no build step. Every rank composites a
translucent gradient of its own over the whole VDS; rank 0 checks the
result against a float64 `under` of all layers and exits non-zero on a
mismatch.

    tw-run -n 2 python3 examples/python/composite.py
    TILEWIRE_C_LIB=/path/to/libtilewire_c.so tw-run -n 4 python3 composite.py
"""
import ctypes
import ctypes.util
import os
import sys

import numpy as np

TW_OK = 0
TW_OP_UNDER = 0
TW_FORMAT_RGBA8 = 0


class Display(ctypes.Structure):
    _fields_ = [("rank", ctypes.c_int32), ("x", ctypes.c_int32), ("y", ctypes.c_int32),
                ("w", ctypes.c_int32), ("h", ctypes.c_int32)]


class PipelineConfig(ctypes.Structure):
    _fields_ = [("vds_width", ctypes.c_int32), ("vds_height", ctypes.c_int32),
                ("tile_width", ctypes.c_int32), ("tile_height", ctypes.c_int32),
                ("op", ctypes.c_int), ("format", ctypes.c_int),
                ("error_budget_lsb", ctypes.c_double),
                ("displays", ctypes.POINTER(Display)), ("display_count", ctypes.c_int32),
                ("packet_bytes", ctypes.c_size_t),
                ("user_operator", ctypes.c_void_p), ("max_images_per_rank", ctypes.c_int32)]


class Image(ctypes.Structure):
    _fields_ = [("format", ctypes.c_int), ("width", ctypes.c_int32), ("height", ctypes.c_int32),
                ("stride", ctypes.c_size_t), ("color", ctypes.c_void_p),
                ("depth", ctypes.POINTER(ctypes.c_float)),
                ("x", ctypes.c_int32), ("y", ctypes.c_int32), ("layer", ctypes.c_int32)]


class Framebuffer(ctypes.Structure):
    _fields_ = [("format", ctypes.c_int), ("display", ctypes.c_int32),
                ("x", ctypes.c_int32), ("y", ctypes.c_int32), ("w", ctypes.c_int32),
                ("h", ctypes.c_int32), ("stride", ctypes.c_size_t), ("color", ctypes.c_void_p),
                ("depth", ctypes.POINTER(ctypes.c_float))]


class FrameStats(ctypes.Structure):
    _fields_ = [("frame", ctypes.c_uint32),
                ("total_ms", ctypes.c_double), ("exchange_ms", ctypes.c_double),
                ("route_ms", ctypes.c_double), ("composite_ms", ctypes.c_double),
                ("display_ms", ctypes.c_double),
                ("stages", ctypes.c_uint32), ("display_tiles", ctypes.c_uint32),
                ("packets_sent", ctypes.c_uint64), ("bytes_sent", ctypes.c_uint64),
                ("bytes_received", ctypes.c_uint64), ("pixels_composited", ctypes.c_uint64),
                ("intermediate", ctypes.c_int), ("error_bound_lsb", ctypes.c_double),
                ("connected_peers", ctypes.c_uint32), ("queue_pairs", ctypes.c_uint32),
                ("registered_bytes", ctypes.c_uint64)]


def load():
    path = os.environ.get("TILEWIRE_C_LIB") or ctypes.util.find_library("tilewire_c")
    if not path:
        sys.exit("composite.py: set TILEWIRE_C_LIB to libtilewire_c.so (not found on the "
                 "library path)")
    lib = ctypes.CDLL(path)
    lib.tw_last_error.restype = ctypes.c_char_p
    lib.tw_status_name.restype = ctypes.c_char_p
    lib.tw_context_describe.restype = ctypes.c_char_p
    lib.tw_context_open.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_void_p)]
    for name in ("tw_context_rank", "tw_context_size", "tw_context_barrier",
                 "tw_context_close", "tw_context_describe", "tw_pipeline_destroy"):
        getattr(lib, name).argtypes = [ctypes.c_void_p]
    lib.tw_pipeline_config_init.argtypes = [ctypes.POINTER(PipelineConfig)]
    lib.tw_pipeline_create.argtypes = [ctypes.c_void_p, ctypes.POINTER(PipelineConfig),
                                       ctypes.POINTER(ctypes.c_void_p)]
    lib.tw_composite.argtypes = [ctypes.c_void_p, ctypes.POINTER(Image), ctypes.c_double]
    lib.tw_framebuffer_get.argtypes = [ctypes.c_void_p, ctypes.POINTER(Framebuffer)]
    lib.tw_frame_stats_get.argtypes = [ctypes.c_void_p, ctypes.POINTER(FrameStats)]
    return lib


def checked(lib, status, what):
    if status != TW_OK:
        sys.exit("composite.py: %s: %s: %s" % (what, lib.tw_status_name(status).decode(),
                                              lib.tw_last_error().decode()))


def layer(rank, width, height):
    """Rank r's premultiplied RGBA8 layer: a horizontal gradient, alpha by rank."""
    a = 70 + 40 * (rank % 4)
    x = np.arange(width)
    img = np.zeros((height, width, 4), dtype=np.uint8)
    img[..., 0] = (a * x // (width - 1)).astype(np.uint8)
    img[..., 1] = a * (rank % 3) // 2
    img[..., 2] = a // 3
    img[..., 3] = a
    return img


def main():
    lib = load()
    ctx = ctypes.c_void_p()
    checked(lib, lib.tw_context_open(None, ctypes.byref(ctx)), "tw_context_open")
    rank, size = lib.tw_context_rank(ctx), lib.tw_context_size(ctx)
    width, height = 160, 96

    cfg = PipelineConfig()
    lib.tw_pipeline_config_init(ctypes.byref(cfg))  # under, RGBA8, rank 0 shows the VDS
    cfg.vds_width, cfg.vds_height = width, height
    cfg.tile_width = cfg.tile_height = 64
    pipe = ctypes.c_void_p()
    checked(lib, lib.tw_pipeline_create(ctx, ctypes.byref(cfg), ctypes.byref(pipe)),
            "tw_pipeline_create")

    pixels = np.ascontiguousarray(layer(rank, width, height))
    img = Image(format=TW_FORMAT_RGBA8, width=width, height=height, stride=0,
                color=pixels.ctypes.data, depth=None, x=0, y=0, layer=rank)
    checked(lib, lib.tw_composite(pipe, ctypes.byref(img), 30.0), "tw_composite")

    fb, st = Framebuffer(), FrameStats()
    checked(lib, lib.tw_framebuffer_get(pipe, ctypes.byref(fb)), "tw_framebuffer_get")
    checked(lib, lib.tw_frame_stats_get(pipe, ctypes.byref(st)), "tw_frame_stats_get")
    status = 0
    if fb.color:
        # A numpy view of the framebuffer (valid until the next composite).
        buf = (ctypes.c_uint8 * (fb.stride * fb.h)).from_address(fb.color)
        got = np.frombuffer(buf, dtype=np.uint8).reshape(fb.h, fb.stride)[:, :fb.w * 4]
        got = got.reshape(fb.h, fb.w, 4).astype(np.float64)
        # float64 `under`, nearest (largest layer) first.
        acc = np.zeros((height, width, 4))
        for r in reversed(range(size)):
            acc += (1 - acc[..., 3:4]) * layer(r, width, height) / 255.0
        worst = float(np.abs(got - acc * 255.0).max())
        print("composite.py: %d ranks composited %dx%d through the C interface on %s; worst error "
              "%.4f LSB (bound %.4f), frame %.3f ms"
              % (size, fb.w, fb.h, lib.tw_context_describe(ctx).decode(), worst,
                 st.error_bound_lsb, st.total_ms))
        if worst > st.error_bound_lsb + 1e-9:
            print("composite.py: error %.4f LSB exceeds the bound" % worst, file=sys.stderr)
            status = 1
    checked(lib, lib.tw_context_barrier(ctx), "tw_context_barrier")
    lib.tw_pipeline_destroy(pipe)
    lib.tw_context_close(ctx)
    return status


if __name__ == "__main__":
    sys.exit(main())
