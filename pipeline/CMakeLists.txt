# pipeline/: layout, router, stage engine, display sinks, the frame API
# (tilewire::pipeline). Builds on verbs/, barrier/ and compositor/.
tw_add_layer(pipeline
  SOURCES src/layout.cpp src/router.cpp src/image.cpp src/stage_engine.cpp src/pipeline.cpp src/png_sink.cpp
  PUBLIC_DEPS tilewire::verbs tilewire::barrier tilewire::compositor
  PRIVATE_DEPS PkgConfig::PNG)

# The layout and router alone (no transport): what the fuzz target and the
# router benchmark link.
add_library(tw_pipeline_routing STATIC src/layout.cpp src/router.cpp)
target_include_directories(tw_pipeline_routing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tw_pipeline_routing PUBLIC tilewire::verbs tilewire::compositor PRIVATE tw_build_flags)
