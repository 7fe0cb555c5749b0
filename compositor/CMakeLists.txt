# compositor/: pixel formats, operators, SIMD kernels (tilewire::compositor). Depends on nothing in tilewire.
tw_add_layer(compositor
  SOURCES src/simd.cpp
  PUBLIC_DEPS
  PRIVATE_DEPS hwy::hwy)
