# examples/: small programs that link tilewire as a user would.
add_executable(tile_stream tile_stream.cpp)
target_link_libraries(tile_stream PRIVATE tilewire::verbs tilewire::compositor tw_build_flags)
