# tests/: GoogleTest suites, registered with CTest one test case at a time.
include(GoogleTest)

add_library(tw_test_support STATIC multiprocess.cpp)
target_include_directories(tw_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tw_test_support PUBLIC tilewire::verbs GTest::gtest PRIVATE tw_build_flags)

add_executable(tw_tests_verbs test_uri_probe.cpp test_bootstrap.cpp test_transport.cpp test_channel.cpp)
target_link_libraries(tw_tests_verbs PRIVATE tw_test_support tilewire::verbs tilewire::compositor GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_verbs DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "verbs;host")
