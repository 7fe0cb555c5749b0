# tests/loopback/: the loopback test transport ("loop", ranks as threads,
# faults injected), a library of the tests alone: never installed. Linked
# whole (its registration with Device::open is a static initializer that
# nothing else references).
add_library(tw_loopback STATIC loopback_device.cpp)
target_include_directories(tw_loopback PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tw_loopback PUBLIC tilewire::verbs PRIVATE tw_build_flags)
add_library(tw_loopback_whole INTERFACE)
target_link_libraries(tw_loopback_whole INTERFACE "$<LINK_LIBRARY:WHOLE_ARCHIVE,tw_loopback>")
