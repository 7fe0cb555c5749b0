# libFuzzer targets (clang only): configure with the `fuzz` preset.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "TW_BUILD_FUZZ needs clang (libFuzzer): use the fuzz preset (CXX=clang++)")
endif()
add_executable(tw_fuzz_router fuzz_router.cpp)
target_include_directories(tw_fuzz_router PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_options(tw_fuzz_router PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
target_link_options(tw_fuzz_router PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(tw_fuzz_router PRIVATE tilewire::routing tw_build_flags)
set(TW_FUZZ_SECONDS 30 CACHE STRING "How long the fuzz.router test fuzzes")
# Run briefly in CI: a fixed seed and time budget; the checked-in seeds
# (tests/fuzz/corpus/router: a tile wall with two displays, ragged tiles
# with tied layers and sources off the VDS, a full overlap) are read, new
# inputs go to a scratch directory.
add_test(NAME fuzz.router
         COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
                 sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/corpus' && mkdir -p '${CMAKE_CURRENT_BINARY_DIR}/corpus' && exec '$<TARGET_FILE:tw_fuzz_router>' -seed=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/' -max_total_time=${TW_FUZZ_SECONDS} -print_final_stats=1 '${CMAKE_CURRENT_BINARY_DIR}/corpus' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/router'")
set_tests_properties(fuzz.router PROPERTIES LABELS "fuzz" TIMEOUT 300)

# The receive path's packet check, compiled in here so libFuzzer sees its
# branches; seeds in tests/fuzz/corpus/packet (packets of each kind that
# pass: a blend row band, a middle stage's wider intermediate, a display
# packet, an empty one, a packed depth packet, an abort).
add_executable(tw_fuzz_packet fuzz_packet.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/packet_check.cpp)
target_include_directories(tw_fuzz_packet PRIVATE ${PROJECT_SOURCE_DIR}/pipeline/src ${PROJECT_SOURCE_DIR}/pipeline/include)
target_compile_options(tw_fuzz_packet PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
target_link_options(tw_fuzz_packet PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(tw_fuzz_packet PRIVATE tilewire::routing tilewire::verbs tilewire::compositor tilewire::barrier tw_build_flags)
add_test(NAME fuzz.packet
         COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
                 sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/corpus-packet' && mkdir -p '${CMAKE_CURRENT_BINARY_DIR}/corpus-packet' && exec '$<TARGET_FILE:tw_fuzz_packet>' -seed=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/packet-' -max_total_time=${TW_FUZZ_SECONDS} -print_final_stats=1 '${CMAKE_CURRENT_BINARY_DIR}/corpus-packet' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/packet'")
set_tests_properties(fuzz.packet PROPERTIES LABELS "fuzz" TIMEOUT 300)

# A whole ring slot (header and packet) through the channel's receive path
# on the loopback transport, then the packet check; seeds in
# tests/fuzz/corpus/slot (the packet seeds in a slot, one with a length past it).
add_executable(tw_fuzz_slot fuzz_slot.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/packet_check.cpp)
target_include_directories(tw_fuzz_slot PRIVATE ${PROJECT_SOURCE_DIR}/pipeline/src ${PROJECT_SOURCE_DIR}/pipeline/include)
target_compile_options(tw_fuzz_slot PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
target_link_options(tw_fuzz_slot PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(tw_fuzz_slot PRIVATE tilewire::routing tilewire::verbs tilewire::compositor tilewire::barrier tw_build_flags)
add_test(NAME fuzz.slot
         COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
                 sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/corpus-slot' && mkdir -p '${CMAKE_CURRENT_BINARY_DIR}/corpus-slot' && exec '$<TARGET_FILE:tw_fuzz_slot>' -seed=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/slot-' -max_total_time=${TW_FUZZ_SECONDS} -print_final_stats=1 '${CMAKE_CURRENT_BINARY_DIR}/corpus-slot' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/slot'")
set_tests_properties(fuzz.slot PROPERTIES LABELS "fuzz" TIMEOUT 300)
