# support/: what the tools and the benchmarks share and the library does not
# need: the hwloc topology, core binding, a free loopback port and a job of
# forked ranks started from one command, test scenes with their float64
# reference, the demo's volume and ray caster, and the command-line layer
# every program shares (cli.hpp) (tw_support, not installed); and the PNG
# plots' raster (tw_canvas). All in namespace tw::support.
add_library(tw_support STATIC topology.cpp loopback_port.cpp local_job.cpp scenes.cpp volume_scene.cpp program_knobs.cpp
            cli.cpp)
target_include_directories(tw_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tw_support PUBLIC tilewire::core tilewire::job tilewire::compositor tilewire::routing nlohmann_json::nlohmann_json PkgConfig::HWLOC CLI11::CLI11 PRIVATE tw_build_flags)
# The ray caster is the demo's frame time: its inner loop wants -O3 (inlining, unrolling).
set_source_files_properties(volume_scene.cpp PROPERTIES COMPILE_OPTIONS "-O3")

# The raster the PNG plots draw on (tw-model's and tw-accuracy's), written
# through the pipeline's PNG writer.
add_library(tw_canvas STATIC canvas.cpp)
target_include_directories(tw_canvas PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tw_canvas PUBLIC tilewire::pipeline PRIVATE tw_build_flags)
