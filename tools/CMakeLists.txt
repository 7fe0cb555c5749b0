# tools/: tw-info, tw-run, tw-demo and tw-model (the topology helpers are in support/).

add_executable(tw-info tw-info/main.cpp)
target_compile_definitions(tw-info PRIVATE TW_VERSION="${PROJECT_VERSION}")
target_link_libraries(tw-info PRIVATE tilewire::verbs tilewire::compositor tw_support CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json tw_build_flags)

add_executable(tw-run tw-run/main.cpp)
target_link_libraries(tw-run PRIVATE tw_support CLI11::CLI11 fmt::fmt tw_build_flags)

install(TARGETS tw-info tw-run)

# The demo; its live view (--serve) where the relay is built.
if(TARGET tw_relay)
  add_executable(tw-demo tw-demo/main.cpp tw-demo/live_view.cpp)
  target_link_libraries(tw-demo PRIVATE tilewire::relay)
else()
  add_executable(tw-demo tw-demo/main.cpp tw-demo/live_view_off.cpp)
endif()
target_link_libraries(tw-demo PRIVATE tilewire::pipeline tilewire::model tw_support CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-demo)

# The frame-latency model's program (its library: model/).
add_executable(tw-model tw-model/tw_model.cpp tw-model/paper_report.cpp tw-model/validation.cpp tw-model/plot.cpp)
target_link_libraries(tw-model PRIVATE tilewire::model tw_canvas tw_support CLI11::CLI11 fmt::fmt tw_build_flags)
install(TARGETS tw-model)

# The image relay on its own: a remote site's relay, or a second view.
if(TARGET tw_relay)
  add_executable(tw-relay tw-relay/main.cpp)
  target_link_libraries(tw-relay PRIVATE tilewire::relay tw_support CLI11::CLI11 fmt::fmt tw_build_flags)
  install(TARGETS tw-relay)
endif()
