# examples/: small programs that link tilewire as a user would.
add_executable(tile_stream tile_stream.cpp)
target_link_libraries(tile_stream PRIVATE tilewire::verbs tilewire::compositor tw_build_flags)

add_executable(composite_image composite_image.cpp)
target_link_libraries(composite_image PRIVATE tilewire::pipeline tw_build_flags)
