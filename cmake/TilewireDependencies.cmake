# Finds every dependency from its Debian package; a missing one stops configure
# with the name of the package that provides it. Nothing is downloaded.
find_package(PkgConfig)
if(NOT PkgConfig_FOUND)
  message(FATAL_ERROR "pkg-config not found: apt-get install pkg-config")
endif()

# tw_require_pkg(<target-prefix> <pkg-config module> <debian package>)
function(tw_require_pkg prefix module debpkg)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET GLOBAL ${module})
  if(NOT ${prefix}_FOUND)
    message(FATAL_ERROR "tilewire needs ${module} (pkg-config) and it was not found: "
                        "apt-get install ${debpkg}   (or run tools/setup)")
  endif()
endfunction()

tw_require_pkg(IBVERBS libibverbs libibverbs-dev)
tw_require_pkg(HWLOC hwloc libhwloc-dev)
tw_require_pkg(PNG libpng libpng-dev)
if(TW_BUILD_RELAY)
  tw_require_pkg(TURBOJPEG libturbojpeg libturbojpeg0-dev)
  # Boost.Beast (header-only) serves the relay's HTTP and WebSocket.
  find_package(Boost 1.74 QUIET)
  if(NOT Boost_FOUND)
    message(FATAL_ERROR "tilewire's relay needs Boost.Beast: apt-get install libboost-dev   "
                        "(or run tools/setup --relay, or configure with -DTW_BUILD_RELAY=OFF)")
  endif()
endif()

find_package(fmt QUIET CONFIG)
if(NOT fmt_FOUND)
  message(FATAL_ERROR "tilewire needs fmt: apt-get install libfmt-dev   (or run tools/setup)")
endif()
find_package(CLI11 QUIET CONFIG)
if(NOT CLI11_FOUND)
  message(FATAL_ERROR "tilewire needs CLI11: apt-get install libcli11-dev   (or run tools/setup)")
endif()
find_package(nlohmann_json 3 QUIET CONFIG)
if(NOT nlohmann_json_FOUND)
  message(FATAL_ERROR "tilewire's tools need nlohmann-json: apt-get install nlohmann-json3-dev   (or run tools/setup)")
endif()
find_package(Threads REQUIRED)

if(TW_BUILD_TESTS)
  find_package(GTest QUIET CONFIG)
  if(NOT GTest_FOUND)
    message(FATAL_ERROR "tilewire's tests need GoogleTest: apt-get install libgtest-dev "
                        "(or configure with -DTW_BUILD_TESTS=OFF)")
  endif()
endif()
if(TW_BUILD_BENCH)
  find_package(benchmark QUIET CONFIG)
  if(NOT benchmark_FOUND)
    message(FATAL_ERROR "tilewire's benchmarks need Google Benchmark: apt-get install libbenchmark-dev "
                        "(or configure with -DTW_BUILD_BENCH=OFF)")
  endif()
  # pixman is only the peer in the compositor benchmark.
  pkg_check_modules(PIXMAN QUIET IMPORTED_TARGET GLOBAL pixman-1)
  if(NOT PIXMAN_FOUND)
    message(STATUS "pixman not found (apt-get install libpixman-1-dev): the compositor benchmark runs without its pixman peer")
  endif()
endif()

# Open MPI is only the peer of the side-by-side benchmarks.
find_package(MPI QUIET COMPONENTS C)
option(TW_WITH_MPI "Build the MPI side-by-side benchmarks" ${MPI_C_FOUND})
if(TW_WITH_MPI AND NOT MPI_C_FOUND)
  message(FATAL_ERROR "TW_WITH_MPI=ON but MPI was not found: apt-get install libopenmpi-dev openmpi-bin")
endif()

# IceT 2.2 (never downloaded: tools/setup --tests builds it from
# ../shared/icet and passes IceT_DIR): the benchmarks' peer (icet_peer) and
# its own regression tests as a suite (tests/, label icet).
if(TW_WITH_MPI)
  find_package(IceT CONFIG QUIET)
  if(IceT_FOUND)
    message(STATUS "tilewire: IceT ${ICET_VERSION} at ${IceT_DIR}")
  endif()
endif()

# UCX is only the peer of the side-by-side benchmarks (bench/ucx_pingpong).
pkg_check_modules(UCX QUIET IMPORTED_TARGET GLOBAL ucx)
option(TW_WITH_UCX "Build the UCX side-by-side benchmark" ${UCX_FOUND})
if(TW_WITH_UCX AND NOT UCX_FOUND)
  message(FATAL_ERROR "TW_WITH_UCX=ON but UCX was not found: apt-get install libucx-dev ucx-utils")
endif()

# PMIx: where the launcher (Open MPI's mpirun, srun --mpi=pmix) says where
# the bootstrap root is. Optional; Debian's libpmix-dev.
pkg_check_modules(PMIX QUIET IMPORTED_TARGET GLOBAL pmix)
option(TW_WITH_PMIX "Find the bootstrap root through the launcher's PMIx server" ${PMIX_FOUND})
if(TW_WITH_PMIX AND NOT PMIX_FOUND)
  message(FATAL_ERROR "TW_WITH_PMIX=ON but PMIx was not found: apt-get install libpmix-dev")
endif()
