# tests/: GoogleTest suites, registered with CTest one test case at a time.
include(GoogleTest)

add_library(tw_test_support STATIC multiprocess.cpp thread_ranks.cpp)
target_include_directories(tw_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tw_test_support PUBLIC tilewire::verbs tw_support GTest::gtest PRIVATE tw_build_flags)

add_executable(tw_tests_core test_core.cpp)
target_link_libraries(tw_tests_core PRIVATE tilewire::core tilewire::verbs GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_core DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "core;host")

# Channel, barrier and stage-engine protocols on the in-process loopback
# transport, with injected faults (ranks are threads: milliseconds a test).
add_executable(tw_tests_loopback test_loopback.cpp)
target_link_libraries(tw_tests_loopback PRIVATE tw_test_support tilewire::pipeline GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_loopback DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "loopback;host")

add_executable(tw_tests_verbs test_uri_probe.cpp test_bootstrap.cpp test_rendezvous.cpp test_transport.cpp test_channel.cpp)
target_link_libraries(tw_tests_verbs PRIVATE tw_test_support tilewire::verbs tilewire::compositor GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_verbs DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "verbs;host")

# The soft-RoCE suite: the ibverbs backend on rxe devices inside a qemu guest
# (tools/softroce-vm). A guest that fails to boot fails the test.
set(TW_SOFTROCE_RUN ${PROJECT_SOURCE_DIR}/tools/softroce-vm/run)
foreach(mode two-devices loopback)
  add_test(NAME softroce.${mode}
           COMMAND ${TW_SOFTROCE_RUN} -s 3 -m 1024 -t 500 -C ${CMAKE_BINARY_DIR}
                   -- ${CMAKE_CURRENT_SOURCE_DIR}/softroce/suite.sh ${mode} ${CMAKE_BINARY_DIR})
  set_tests_properties(softroce.${mode} PROPERTIES LABELS "softroce" TIMEOUT 560)
endforeach()
# Two rails a rank (ibverbs:rxe0+rxe2 and ibverbs:rxe1+rxe3 on two veth
# wires), one taken down mid-stream and mid-frame (tests/softroce/suite.sh).
add_test(NAME softroce.rails
         COMMAND ${TW_SOFTROCE_RUN} -s 3 -m 1024 -t 500 --setup rails -C ${CMAKE_BINARY_DIR}
                 -- ${CMAKE_CURRENT_SOURCE_DIR}/softroce/suite.sh rails ${CMAKE_BINARY_DIR})
set_tests_properties(softroce.rails PROPERTIES LABELS "softroce" TIMEOUT 560)
# Two guests, two kernels, one rxe device each on an emulated wire: the
# multi-rank tests with their ranks split between the guests, and the
# benchmarks across them (tests/softroce/two-guests.sh).
add_test(NAME softroce.two-guests
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/softroce/two-guests.sh ${TW_SOFTROCE_RUN} ${CMAKE_BINARY_DIR})
set_tests_properties(softroce.two-guests PROPERTIES LABELS "softroce" TIMEOUT 560)
# The harness's own failure paths, on the host.
add_test(NAME softroce.harness.no_kernel
         COMMAND ${CMAKE_COMMAND} -E env TW_SOFTROCE_KERNEL=/nonexistent/vmlinuz-0.0 ${TW_SOFTROCE_RUN} true)
set_tests_properties(softroce.harness.no_kernel PROPERTIES LABELS "harness;host"
                     PASS_REGULAR_EXPRESSION "no kernel with rdma_rxe found")
add_test(NAME softroce.harness.timeout COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/softroce/expect-timeout.sh ${TW_SOFTROCE_RUN})
set_tests_properties(softroce.harness.timeout PROPERTIES LABELS "harness;host" TIMEOUT 120)

add_executable(tw_tests_compositor test_compositor.cpp test_depth24.cpp)
target_link_libraries(tw_tests_compositor PRIVATE tilewire::compositor GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_compositor DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "compositor;host")

# The adversarial search against the error bounds (docs/ACCURACY.md).
add_executable(tw_tests_error_bounds test_error_bounds.cpp)
target_link_libraries(tw_tests_error_bounds PRIVATE tilewire::compositor GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_error_bounds DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "compositor;host")

# The example runs for real, two ranks under tw-run.
add_test(NAME example.tile_stream COMMAND $<TARGET_FILE:tw-run> -n 2 --timeout 60 $<TARGET_FILE:tile_stream> 200)
set_tests_properties(example.tile_stream PROPERTIES LABELS "host")

# The ping-pong benchmarks' protocols run to the end (a lost message or a
# credit never returned times out and fails): the channel mode with an idle
# peer on each side's queue, and the UCX peer where it was built. Functional
# only: a few hundred iterations, no figure is checked.
if(TW_BUILD_BENCH)
  add_test(NAME bench.tw_pingpong_channel
           COMMAND sh -c "'$<TARGET_FILE:tw-run>' -n 3 --timeout 60 '$<TARGET_FILE:tw-pingpong>' -d shm --channel --idle-peers -a -n 200 && '$<TARGET_FILE:tw-run>' -n 2 --timeout 60 '$<TARGET_FILE:tw-pingpong>' -d shm --channel --bw -s 65536 -n 500")
  set_tests_properties(bench.tw_pingpong_channel PROPERTIES LABELS "host" TIMEOUT 150)
  if(TW_WITH_UCX)
    add_test(NAME bench.ucx_pingpong
             COMMAND sh -c "for m in '-a -n 200' '--bw -s 1048576 -n 50' '--bw --touch -s 1048576 -n 50' '-s 64 -n 200 --server 127.0.0.1' '--beside shm -s 4096 -n 3000'; do '$<TARGET_FILE:tw-run>' -n 2 --timeout 60 '$<TARGET_FILE:ucx_pingpong>' $m || exit 1; done")
    set_tests_properties(bench.ucx_pingpong PROPERTIES LABELS "host" TIMEOUT 300 ENVIRONMENT "UCX_TLS=tcp,sm,self")
  endif()
endif()

# bench/report: its reading and tables on recorded outputs, and a --quick
# run whose report must have every section, figure command and plot.
add_test(NAME report.parsing COMMAND /usr/bin/python3 -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR}/report)
set_tests_properties(report.parsing PROPERTIES LABELS "report;host" TIMEOUT 60)
if(TW_BUILD_BENCH)
  add_test(NAME report.quick COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/check_quick.py ${PROJECT_SOURCE_DIR}
                                     ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/report-quick)
  set_tests_properties(report.quick PROPERTIES LABELS "report;host" TIMEOUT 900)
endif()

add_executable(tw_tests_barrier test_barrier.cpp)
target_link_libraries(tw_tests_barrier PRIVATE tw_test_support tilewire::barrier tilewire::routing GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_barrier DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "barrier;host")

add_executable(tw_tests_routing test_routing.cpp test_candidate_search.cpp)
target_link_libraries(tw_tests_routing PRIVATE tilewire::routing GTest::gtest_main tw_build_flags)
target_include_directories(tw_tests_routing PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/routing/src)
gtest_discover_tests(tw_tests_routing DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "routing;host")

# The stage engine's frame plan, a pure function (internal to pipeline/).
add_executable(tw_tests_frame_plan test_frame_plan.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/frame_plan.cpp)
target_include_directories(tw_tests_frame_plan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/pipeline/src)
target_link_libraries(tw_tests_frame_plan PRIVATE tilewire::routing GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_frame_plan DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "pipeline;host")

add_executable(tw_tests_pipeline test_pipeline.cpp test_pipeline_depth24.cpp test_pipeline_declare.cpp test_pipeline_predict.cpp
                                 test_pipeline_user_operator.cpp test_pipeline_images.cpp test_liveness.cpp)
target_link_libraries(tw_tests_pipeline PRIVATE tw_test_support tilewire::pipeline GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_pipeline DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "pipeline;host")

# Whole frames against float64 on every scene through the frame API, forked
# ranks on shm: tw-accuracy --frame exits non-zero when an error exceeds its
# bound, a depth pixel differs or over and under disagree beyond theirs.
if(TW_BUILD_BENCH)
  add_test(NAME accuracy.frame
           COMMAND $<TARGET_FILE:tw-accuracy> --frame --ranks 2,4,8 --hard-ranks 8 -W 160 -H 96
                   --frames 2 --min-seconds 0 --rounds 1)
  set_tests_properties(accuracy.frame PROPERTIES LABELS "pipeline;host" TIMEOUT 300)
endif()

# The frame-API example and the demo run for real (4 ranks on shm).
add_test(NAME example.composite_image
         COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 60 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/composite_image.png)
set_tests_properties(example.composite_image PROPERTIES LABELS "host")
# Both operators checked pixel by pixel against the volume in one piece.
# The image relay: the server from a client's side, its sink, its codecs.
add_executable(tw_tests_relay test_relay.cpp)
target_link_libraries(tw_tests_relay PRIVATE tilewire::relay Boost::headers nlohmann_json::nlohmann_json GTest::gtest_main tw_build_flags)
gtest_discover_tests(tw_tests_relay DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "relay;host")
# ... and in a real browser: headless Chromium on tw-demo --serve (not under
# the sanitizers, whose demo is too slow to watch). Screenshot in relay-browser/.
if(NOT TW_SANITIZE)
  add_test(NAME relay.browser
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/relay/browser_test.py
                   $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo> ${CMAKE_CURRENT_BINARY_DIR}/relay-browser)
  set_tests_properties(relay.browser PROPERTIES LABELS "relay;host" TIMEOUT 400)
  add_test(NAME relay.stalled_viewer
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/relay/stalled_viewer_test.py
                   $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
  set_tests_properties(relay.stalled_viewer PROPERTIES LABELS "relay;host" TIMEOUT 400)
endif()

add_test(NAME example.custom_operators
         COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:custom_operators> ${CMAKE_CURRENT_BINARY_DIR}/custom_operators)
set_tests_properties(example.custom_operators PROPERTIES LABELS "host" TIMEOUT 180)
# Exit status and every display's PNG of the last frame.
add_test(NAME demo.tw_demo_wall
         COMMAND sh -c "rm -rf \"$1\" && \"$2\" -n 4 --timeout 120 \"$3\" --size 320x240 --voxels 48 --frames 2 --mode iso --displays 2x2 --out \"$1\" && for d in 0 1 2 3; do test -s \"$1/frame-0001-d$d.png\" || { echo \"no $1/frame-0001-d$d.png\"; exit 1; }; done"
                 sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-test $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
set_tests_properties(demo.tw_demo_wall PROPERTIES LABELS "host" TIMEOUT 300)
# The demo with every brick's footprint predicted from the camera (no
# exchange) writes the exchanged run's frames, byte for byte.
add_test(NAME demo.tw_demo_predicted
         COMMAND sh -c "rm -rf \"$1\" \"$2\" && \"$3\" -n 4 --timeout 120 \"$4\" --size 320x240 --voxels 48 --frames 2 --out \"$1\" && \"$3\" -n 4 --timeout 120 \"$4\" --size 320x240 --voxels 48 --frames 2 --predict --out \"$2\" && cmp \"$1/frame-0000.png\" \"$2/frame-0000.png\" && cmp \"$1/frame-0001.png\" \"$2/frame-0001.png\""
                 sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-exchanged ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-predicted
                 $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
set_tests_properties(demo.tw_demo_predicted PROPERTIES LABELS "host" TIMEOUT 300)

# The installed package as a renderer's build sees it: install to a prefix,
# build an out-of-tree program through find_package and through pkg-config,
# run both on two ranks (exit status, a pixel checked). Not in sanitizer
# builds: their libraries need the sanitizer's runtime in the consumer too.
if(TW_SANITIZE STREQUAL "")
  add_test(NAME install.consumers
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/consumer)
  set_tests_properties(install.consumers PROPERTIES LABELS "host" TIMEOUT 300)
endif()

# tw-model's arithmetic, its readers and its fit, and the program itself
# (with the benchmarks, where the model lives).
if(TARGET tw_frame_model)
  add_executable(tw_tests_model test_frame_model.cpp)
  target_link_libraries(tw_tests_model PRIVATE tw_frame_model GTest::gtest_main tw_build_flags)
  gtest_discover_tests(tw_tests_model DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "model;host")
endif()
if(TARGET tw-model)
  add_test(NAME model.tw_model COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/model_cli.sh $<TARGET_FILE:tw-model>)
  set_tests_properties(model.tw_model PROPERTIES LABELS "model;host" TIMEOUT 120)
  # The demo's first frame's layout, written and read back by tw-model.
  add_test(NAME model.demo_layout
           COMMAND sh -c "rm -rf \"$1\" && \"$2\" -n 4 --timeout 120 \"$3\" --size 320x240 --voxels 48 --frames 1 --displays 2x2 --out \"$1\" --layout-out \"$1/layout.json\" && \"$4\" --layout \"$1/layout.json\" --json > \"$1/model.json\" && grep -q '\"ranks\":4' \"$1/model.json\" && grep -q '\"peers_max\"' \"$1/model.json\""
                   sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-layout $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo> $<TARGET_FILE:tw-model>)
  set_tests_properties(model.demo_layout PROPERTIES LABELS "model;host" TIMEOUT 300)
endif()

# The C interface from C, on three ranks (exit status and pixels checked).
add_executable(tw_test_capi capi/test_capi.c)
set_target_properties(tw_test_capi PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(tw_test_capi PRIVATE tilewire::c m tw_build_flags)
add_test(NAME capi.c COMMAND $<TARGET_FILE:tw-run> -n 3 --timeout 120 $<TARGET_FILE:tw_test_capi>)
set_tests_properties(capi.c PROPERTIES LABELS "capi;host" TIMEOUT 180)
# The example programs of the C interface: C, and Python through ctypes
# (Debian's python3 with numpy; not in sanitizer builds, whose runtime
# would have to be preloaded into the interpreter).
add_test(NAME capi.example_c COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:composite_c>)
set_tests_properties(capi.example_c PROPERTIES LABELS "capi;host" TIMEOUT 180)
if(TARGET composite_fortran)
  add_test(NAME capi.example_fortran COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:composite_fortran>)
  set_tests_properties(capi.example_fortran PROPERTIES LABELS "capi;host" TIMEOUT 180)
endif()
if(NOT TW_SANITIZE)
  add_test(NAME capi.python
           COMMAND ${CMAKE_COMMAND} -E env TILEWIRE_C_LIB=$<TARGET_FILE:tilewire_c>
                   $<TARGET_FILE:tw-run> -n 3 --timeout 120 /usr/bin/python3
                   ${PROJECT_SOURCE_DIR}/examples/python/composite.py)
  set_tests_properties(capi.python PROPERTIES LABELS "capi;host" TIMEOUT 180)
endif()

# Launchers with no TW_* variable: Open MPI's mpirun (the root through
# PMIx), srun's variables, and an MPI program over its own communicators
# (tilewire::mpi). Not in sanitizer builds: Open MPI's own allocations are
# not the sanitizers' business.
if(NOT TW_SANITIZE)
  set(TW_LAUNCH ${CMAKE_CURRENT_SOURCE_DIR}/launchers/launch.sh)
  add_test(NAME launch.slurm_variables
           COMMAND ${TW_LAUNCH} slurm 3 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/launch-slurm.png)
  set_tests_properties(launch.slurm_variables PROPERTIES LABELS "launch;host" TIMEOUT 180)
  if(TW_WITH_PMIX AND TW_WITH_MPI)
    add_test(NAME launch.mpirun_without_tw
             COMMAND ${TW_LAUNCH} mpirun 3 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/launch-mpirun.png)
    add_test(NAME launch.mpirun_c_example COMMAND ${TW_LAUNCH} mpirun 2 $<TARGET_FILE:composite_c>)
    set_tests_properties(launch.mpirun_without_tw launch.mpirun_c_example PROPERTIES LABELS "launch;host" TIMEOUT 180)
  endif()
  if(TARGET mpi_composite)
    add_test(NAME launch.mpi_communicators COMMAND ${TW_LAUNCH} mpirun 4 $<TARGET_FILE:mpi_composite>)
    # The C interface over communicators (tw_context_open_mpi).
    add_executable(tw_test_capi_mpi capi/test_capi_mpi.c)
    set_target_properties(tw_test_capi_mpi PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_link_libraries(tw_test_capi_mpi PRIVATE tilewire::c MPI::MPI_C m tw_build_flags)
    add_test(NAME launch.capi_mpi_communicators COMMAND ${TW_LAUNCH} mpirun 4 $<TARGET_FILE:tw_test_capi_mpi>)
    set_tests_properties(launch.mpi_communicators launch.capi_mpi_communicators PROPERTIES LABELS "launch;capi;host" TIMEOUT 180)
  endif()
endif()
