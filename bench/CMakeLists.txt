# bench/: benchmarks. Every program prints what it ran on and, with --json,
# the same figures with named fields.
add_library(tw_bench_common STATIC common/report.cpp)
target_include_directories(tw_bench_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(tw_bench_common PUBLIC tw_support nlohmann_json::nlohmann_json CLI11::CLI11 PRIVATE tw_build_flags)

add_executable(tw-pingpong tw_pingpong.cpp)
target_link_libraries(tw-pingpong PRIVATE tw_bench_common tw_support tilewire::channel CLI11::CLI11 fmt::fmt tw_build_flags)

add_executable(shm_floor shm_floor.cpp)
target_link_libraries(shm_floor PRIVATE tw_bench_common tw_support CLI11::CLI11 fmt::fmt tw_build_flags)

if(TW_WITH_MPI)
  add_executable(mpi_pingpong mpi_pingpong.cpp)
  # OMPI_SKIP_MPICXX: the C API is all we use; the deprecated C++ bindings need another library.
  target_compile_definitions(mpi_pingpong PRIVATE OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  target_link_libraries(mpi_pingpong PRIVATE tw_bench_common tw_support MPI::MPI_C CLI11::CLI11 fmt::fmt tw_build_flags)
endif()
if(TW_WITH_UCX)
  add_executable(ucx_pingpong ucx_pingpong.cpp)
  target_link_libraries(ucx_pingpong PRIVATE tw_bench_common tw_support tilewire::job PkgConfig::UCX CLI11::CLI11 fmt::fmt tw_build_flags)
endif()
install(TARGETS tw-pingpong)

# Compositor throughput beside pixman, memcpy, a triad and the compiler's
# auto-vectorised loop (that one TU is built for this CPU on purpose).
add_executable(compositor_bench compositor_bench.cpp compositor_baseline.cpp)
set_source_files_properties(compositor_baseline.cpp PROPERTIES COMPILE_OPTIONS "-O3;-march=native")
target_link_libraries(compositor_bench PRIVATE tilewire::compositor benchmark::benchmark tw_build_flags)
if(PIXMAN_FOUND)
  target_compile_definitions(compositor_bench PRIVATE TW_HAVE_PIXMAN)
  target_link_libraries(compositor_bench PRIVATE PkgConfig::PIXMAN)
endif()

add_executable(tw-barrier tw_barrier.cpp)
target_link_libraries(tw-barrier PRIVATE tw_bench_common tw_support tilewire::barrier tilewire::routing CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-barrier)
if(TW_WITH_MPI)
  add_executable(mpi_barrier mpi_barrier.cpp)
  target_compile_definitions(mpi_barrier PRIVATE OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  target_link_libraries(mpi_barrier PRIVATE tw_bench_common tw_support MPI::MPI_C CLI11::CLI11 fmt::fmt tw_build_flags)
endif()

add_executable(router_bench router_bench.cpp)
target_link_libraries(router_bench PRIVATE tilewire::routing benchmark::benchmark tw_build_flags)

add_executable(tw-pipeline tw_pipeline.cpp pipeline_floor.cpp)
target_link_libraries(tw-pipeline PRIVATE tw_bench_common tw_support tilewire::pipeline tilewire::model CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-pipeline)

add_executable(tw-barrier-model barrier_model.cpp)
target_link_libraries(tw-barrier-model PRIVATE tilewire::barrier tw_support CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-barrier-model)

add_executable(tw-accuracy tw_accuracy.cpp frame_accuracy.cpp frame_accuracy_report.cpp)
target_link_libraries(tw-accuracy PRIVATE tw_bench_common tw_canvas tw_support tilewire::compositor tilewire::pipeline CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-accuracy)

# IceT 2.2 as a peer (optional: IceT is not packaged in Debian and is never
# downloaded; tools/setup --tests builds it from ../shared/icet, or pass
# -DIceT_DIR=<its lib dir>; cmake/TilewireDependencies.cmake finds it).
if(TW_WITH_MPI)
  if(IceT_FOUND)
    add_executable(icet_peer peers/icet_peer.cpp)
    target_include_directories(icet_peer PRIVATE ${ICET_INCLUDE_DIRS})
    target_compile_definitions(icet_peer PRIVATE OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
    target_link_libraries(icet_peer PRIVATE tw_bench_common tilewire::model tilewire::routing IceTMPI IceTCore MPI::MPI_C CLI11::CLI11 fmt::fmt tw_build_flags)
  endif()
endif()

if(TARGET tw_relay)
  # The relay's codecs: bytes per frame, encode time and PSNR per codec and quality.
  add_executable(relay_codecs relay_codecs.cpp)
  target_include_directories(relay_codecs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(relay_codecs PRIVATE tw_bench_common tw_support tilewire::relay CLI11::CLI11 fmt::fmt tw_build_flags)
  install(TARGETS relay_codecs)
endif()

# The bootstrap root's set-up collectives against N (tw-run -n N).
add_executable(tw-bootstrap tw_bootstrap.cpp)
target_link_libraries(tw-bootstrap PRIVATE tw_bench_common tw_support tilewire::barrier CLI11::CLI11 fmt::fmt tw_build_flags)
