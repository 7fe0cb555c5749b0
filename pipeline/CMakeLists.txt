# pipeline/: the stage engine, display sinks and the frame API
# (tilewire::pipeline). Builds on routing/, verbs/, barrier/ and compositor/.
tw_add_layer(pipeline
  SOURCES src/image.cpp src/frame_plan.cpp src/stage_engine.cpp src/stage_grants.cpp src/connections.cpp src/packet_check.cpp src/stage_pixels.cpp src/worker_pool.cpp src/ahead_thread.cpp src/pipeline.cpp src/png_sink.cpp
  PUBLIC_DEPS tilewire::routing tilewire::channel tilewire::barrier tilewire::compositor
  PRIVATE_DEPS PkgConfig::PNG)

