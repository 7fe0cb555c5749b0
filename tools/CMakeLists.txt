# tools/: tw-info, tw-run and their shared helpers.
add_library(tw_tools_common STATIC common/topology.cpp)
target_include_directories(tw_tools_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(tw_tools_common PUBLIC tilewire::verbs PkgConfig::HWLOC PRIVATE tw_build_flags)

add_executable(tw-info tw-info/main.cpp)
target_compile_definitions(tw-info PRIVATE TW_VERSION="${PROJECT_VERSION}")
target_link_libraries(tw-info PRIVATE tilewire::verbs tilewire::compositor tw_tools_common CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json tw_build_flags)

add_executable(tw-run tw-run/main.cpp)
target_link_libraries(tw-run PRIVATE tw_tools_common CLI11::CLI11 fmt::fmt tw_build_flags)

install(TARGETS tw-info tw-run)

add_executable(tw-demo tw-demo/main.cpp tw-demo/scene.cpp)
target_link_libraries(tw-demo PRIVATE tilewire::pipeline CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-demo)
