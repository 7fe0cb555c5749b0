# relay/: the image relay (tilewire::relay): the relay server (HTTP and
# WebSocket with Boost.Beast), the display sink that feeds it, the codecs
# (TurboJPEG, libpng) and the viewer page compiled in. Builds on pipeline/.
set(page_header ${CMAKE_CURRENT_BINARY_DIR}/generated/page.hpp)
add_custom_command(OUTPUT ${page_header}
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/page/index.html -DOUT=${page_header}
          -DNAME=kViewerPage -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
  DEPENDS page/index.html ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
  COMMENT "Embedding the viewer page")
tw_add_layer(relay
  SOURCES src/codec.cpp src/server.cpp src/feed.cpp src/relay_sink.cpp src/upstream.cpp ${page_header}
  PUBLIC_DEPS tilewire::pipeline
  PRIVATE_DEPS PkgConfig::TURBOJPEG PkgConfig::PNG Boost::headers nlohmann_json::nlohmann_json Threads::Threads
  EXPORT tilewireRelayTargets)
# find_package(tilewire COMPONENTS relay): its own export, whose config
# finds TurboJPEG, Boost and nlohmann-json (the static library's links).
install(EXPORT tilewireRelayTargets NAMESPACE tilewire:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
target_include_directories(tw_relay PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
