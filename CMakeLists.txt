# tilewire: RDMA transport for parallel image compositing (see README.md).
cmake_minimum_required(VERSION 3.25)
project(tilewire VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(TW_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TW_BUILD_BENCH "Build the benchmarks" ON)
option(TW_BUILD_RELAY "Build the image relay (tilewire::relay, tw-relay, tw-demo --serve; Boost.Beast, TurboJPEG)" ON)
set(TW_SANITIZE "" CACHE STRING "Sanitizers to build with: address,undefined or thread (empty: none)")
option(TW_WERROR "Treat warnings as errors" OFF)
option(TW_BUILD_FUZZ "Build the libFuzzer targets (clang)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TilewireCompilerCache)
include(TilewireDependencies)
include(TilewireWarnings)

include(GNUInstallDirs)

add_subdirectory(core)
add_subdirectory(compositor)
add_subdirectory(routing)
add_subdirectory(verbs)
add_subdirectory(barrier)
add_subdirectory(pipeline)
add_subdirectory(model)
if(TW_BUILD_RELAY)
  add_subdirectory(relay)
endif()
if(TW_WITH_MPI)
  add_subdirectory(mpi)
endif()
add_subdirectory(capi)
add_subdirectory(support)
add_subdirectory(tools)
add_subdirectory(examples)
if(TW_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TW_BUILD_TESTS OR TW_BUILD_FUZZ)
  add_subdirectory(tests/loopback)
endif()
if(TW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TW_BUILD_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()

# Installation: `find_package(tilewire)` from another CMake project.
include(CMakePackageConfigHelpers)
install(EXPORT tilewireTargets NAMESPACE tilewire:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
configure_package_config_file(cmake/tilewireConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/tilewireConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/tilewireConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tilewireConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/tilewireConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
# And for builds that are not CMake: `pkg-config --cflags --libs tilewire`.
# Relocatable: the prefix is found from the .pc file's own place, so
# `cmake --install --prefix P` anywhere gives a working file.
file(RELATIVE_PATH TW_PC_TO_PREFIX "/p/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/p")
string(REGEX REPLACE "/$" "" TW_PC_TO_PREFIX "${TW_PC_TO_PREFIX}")
set(TW_PC_PMIX "")
if(TW_WITH_PMIX)
  set(TW_PC_PMIX " pmix")
endif()
configure_file(cmake/tilewire.pc.in ${CMAKE_CURRENT_BINARY_DIR}/tilewire.pc @ONLY)
configure_file(cmake/tilewire-c.pc.in ${CMAKE_CURRENT_BINARY_DIR}/tilewire-c.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tilewire.pc ${CMAKE_CURRENT_BINARY_DIR}/tilewire-c.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
if(TW_BUILD_RELAY)
  configure_file(cmake/tilewire-relay.pc.in ${CMAKE_CURRENT_BINARY_DIR}/tilewire-relay.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tilewire-relay.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endif()
install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR})
