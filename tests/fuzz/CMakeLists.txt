# libFuzzer targets (clang only): configure with the `fuzz` preset.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "TW_BUILD_FUZZ needs clang (libFuzzer): use the fuzz preset (CXX=clang++)")
endif()
set(TW_FUZZ_SECONDS 30 CACHE STRING "How long each fuzz.* test fuzzes")

# tw_fuzz_<name> from SOURCES, and the test fuzz.<name>: run briefly in CI,
# a fixed seed and time budget; the checked-in seeds (corpus/<name>) are
# read, new inputs go to a scratch directory (never into the seeds).
function(tw_fuzz_target name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  set(target tw_fuzz_${name})
  add_executable(${target} ${F_SOURCES})
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests
                             ${PROJECT_SOURCE_DIR}/pipeline/src ${PROJECT_SOURCE_DIR}/pipeline/include)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${target} PRIVATE ${F_LIBS} tw_build_flags)
  set(scratch ${CMAKE_CURRENT_BINARY_DIR}/corpus-${name})
  add_test(NAME fuzz.${name}
           COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
                   sh -c "rm -rf '${scratch}' && mkdir -p '${scratch}' && exec '$<TARGET_FILE:${target}>' -seed=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/${name}-' -max_total_time=${TW_FUZZ_SECONDS} -print_final_stats=1 '${scratch}' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}'")
  set_tests_properties(fuzz.${name} PROPERTIES LABELS "fuzz" TIMEOUT 300 PROCESSORS 1)
  # Each seed on its own, in a process of its own: the run ends in whatever
  # state that input left (a timed run ends wherever the clock stops it), so
  # teardown at exit is checked deterministically, seed by seed.
  file(GLOB seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}/*)
  foreach(seed IN LISTS seeds)
    get_filename_component(seed_name ${seed} NAME)
    add_test(NAME fuzz.${name}.seed.${seed_name}
             COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1 $<TARGET_FILE:${target}> ${seed})
    set_tests_properties(fuzz.${name}.seed.${seed_name} PROPERTIES LABELS "fuzz" TIMEOUT 60)
  endforeach()
endfunction()

# The router against an oracle written in the target; seeds: a tile wall
# with two displays, ragged tiles with tied layers and sources off the VDS,
# a full overlap.
tw_fuzz_target(router SOURCES fuzz_router.cpp LIBS tilewire::routing)
target_include_directories(tw_fuzz_router PRIVATE ${PROJECT_SOURCE_DIR}/routing/src)

# The receive path's packet check, compiled in here so libFuzzer sees its
# branches; seeds: packets of each kind that pass (a blend row band, a middle
# stage's wider intermediate, a display packet, an empty one, a packed depth
# packet, one with the reserved flag bit 2 set).
set(TW_RECEIVE_LIBS tilewire::routing tilewire::channel tw_loopback_whole tilewire::compositor tilewire::barrier)
tw_fuzz_target(packet SOURCES fuzz_packet.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/packet_check.cpp
               LIBS ${TW_RECEIVE_LIBS})

# A whole ring slot (header and packet) through the channel's receive path
# on the loopback transport, then the packet check; seeds: the packet seeds
# in a slot, one with a length past it.
tw_fuzz_target(slot SOURCES fuzz_slot.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/packet_check.cpp
               LIBS ${TW_RECEIVE_LIBS})
