# The frame-latency model (tw_frame_model): the paper's tables, tilewire's
# terms, machine and layout files, the fit to benchmark reports. tw-model
# (bench/CMakeLists.txt) and tests/test_frame_model.cpp use it.
add_library(tw_frame_model STATIC paper.cpp frame_model.cpp model_config.cpp measured_fit.cpp
            scenes.cpp ../pipeline_scene.cpp)
target_include_directories(tw_frame_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tw_frame_model PUBLIC tw_support tilewire::barrier tilewire::routing tilewire::compositor
                      nlohmann_json::nlohmann_json PRIVATE tw_build_flags)
