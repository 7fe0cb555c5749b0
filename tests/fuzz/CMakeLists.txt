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
# Run briefly in CI: a fixed seed and time budget, the seed corpus read-only
# (new inputs go to a scratch directory).
add_test(NAME fuzz.router
         COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
                 sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/corpus' && mkdir -p '${CMAKE_CURRENT_BINARY_DIR}/corpus' && exec '$<TARGET_FILE:tw_fuzz_router>' -seed=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/' -max_total_time=${TW_FUZZ_SECONDS} -print_final_stats=1 '${CMAKE_CURRENT_BINARY_DIR}/corpus'")
set_tests_properties(fuzz.router PROPERTIES LABELS "fuzz" TIMEOUT 300)
