# model/: the frame-latency model (tilewire::model): the Sepia-2 paper's
# tables, tilewire's own terms, machine and layout files, the scene
# layouts the benchmarks draw, and the fit to benchmark reports. tw-model
# (tools/tw-model) is its program; tw-pipeline, the IceT peer and tw-demo
# use its scenes and layout files. find_package(tilewire COMPONENTS model).
tw_add_layer(model
  SOURCES src/paper.cpp src/frame_model.cpp src/model_config.cpp src/measured_fit.cpp
          src/scenes.cpp src/scene_layouts.cpp src/layout_file.cpp
  PUBLIC_DEPS tilewire::barrier tilewire::routing tilewire::compositor nlohmann_json::nlohmann_json
  EXPORT tilewireModelTargets)
install(EXPORT tilewireModelTargets NAMESPACE tilewire:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
