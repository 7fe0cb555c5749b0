# compositor/: pixel formats, operators, SIMD kernels, float64 reference
# (tilewire::compositor). Depends only on core/ (errors, the knob table).
tw_add_layer(compositor
  SOURCES src/pixel.cpp src/simd.cpp src/kernel_level.cpp src/kernels_rgba8.cpp src/kernels_wide_avx2.cpp
          src/kernels_generic.cpp src/convert.cpp src/reference.cpp src/precision.cpp src/dispatch.cpp src/sparse.cpp src/depth24.cpp src/user_operator.cpp
  PUBLIC_DEPS tilewire::core)
# The kernels are the hot path: build them at -O3 whatever the preset says.
# No fused multiply-add contraction: GCC contracts by default even in ISO C++
# mode, and a vectorised body (fused) beside a scalar tail (or another clone)
# would give a pixel different bits depending on where a row starts.
set_source_files_properties(src/kernels_rgba8.cpp src/kernels_wide_avx2.cpp src/kernels_generic.cpp src/convert.cpp src/depth24.cpp PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
