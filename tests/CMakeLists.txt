# tests/: GoogleTest suites, registered with CTest one test case at a time.
#
# What a test declares, so that `ctest -j` and the sanitizer passes choose
# right: its labels (the layer; "host" for everything that runs on the host;
# "threads" where threads run inside one process, the only place
# ThreadSanitizer can see a race: the loopback ranks, the bootstrap's
# rendezvous and liveness threads, the pipeline's worker pool and ahead
# thread, the relay), PROCESSORS 2 where it runs several ranks at once (so
# it runs alone on a two-core machine), and RESOURCE_LOCK softroce_guest for
# the soft-RoCE guests (one at a time). TSan builds only the "threads"
# suites (tsan preset): the others run no thread for it to watch.
include(GoogleTest)
set(TW_TSAN_THREADS_ONLY OFF)
if(TW_SANITIZE STREQUAL "thread")
  set(TW_TSAN_THREADS_ONLY ON)
endif()

# tw_gtest(<target> LABELS <label>... [RANKS]): the suite's cases, labelled
# (with "host"). gtest_discover_tests passes its PROPERTIES through a
# command line and a foreach that split a list, so a test got only its first
# label; the labels are set instead by a file of ours that CTest reads after
# the discovered cases, on the list of their names.
function(tw_gtest target)
  cmake_parse_arguments(ARG "RANKS" "" "LABELS" ${ARGN})
  set(processors 1)
  if(ARG_RANKS)
    set(processors 2)
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_LIST ${target}_TESTS
                       PROPERTIES PROCESSORS ${processors})
  string(JOIN ";" labels ${ARG_LABELS} host)
  set(file ${CMAKE_CURRENT_BINARY_DIR}/${target}_labels.cmake)
  file(WRITE ${file} "if(${target}_TESTS)\n"
                     "  set_tests_properties(\${${target}_TESTS} PROPERTIES LABELS \"${labels}\")\n"
                     "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${file})
endfunction()

add_library(tw_test_support STATIC multiprocess.cpp thread_ranks.cpp)
target_include_directories(tw_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tw_test_support PUBLIC tilewire::channel tw_loopback_whole tw_support GTest::gtest PRIVATE tw_build_flags)

if(NOT TW_TSAN_THREADS_ONLY)
  add_executable(tw_tests_core test_core.cpp)
  target_link_libraries(tw_tests_core PRIVATE tilewire::core tilewire::verbs GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_core LABELS core)
endif()

# Channel, barrier and stage-engine protocols on the in-process loopback
# transport, with injected faults (ranks are threads: milliseconds a test).
add_executable(tw_tests_loopback test_loopback.cpp)
target_link_libraries(tw_tests_loopback PRIVATE tw_test_support tilewire::pipeline GTest::gtest_main tw_build_flags)
tw_gtest(tw_tests_loopback LABELS loopback threads RANKS)

add_executable(tw_tests_verbs test_uri_probe.cpp test_bootstrap.cpp test_rendezvous.cpp test_transport.cpp test_channel.cpp)
target_link_libraries(tw_tests_verbs PRIVATE tw_test_support tilewire::channel tilewire::compositor GTest::gtest_main tw_build_flags)
tw_gtest(tw_tests_verbs LABELS verbs threads RANKS)

# The soft-RoCE suite: the ibverbs backend on rxe devices inside a qemu guest
# (tools/softroce-vm). A guest that fails to boot fails the test. Not in the
# sanitizer builds (the guest runs the default build's binaries); one guest
# at a time, each alone on the host's cores.
if(NOT TW_SANITIZE)
  set(TW_SOFTROCE_RUN ${PROJECT_SOURCE_DIR}/tools/softroce-vm/run)
  set(TW_GUEST_PROPERTIES LABELS "softroce" TIMEOUT 560 PROCESSORS 2 RESOURCE_LOCK softroce_guest)
  foreach(mode two-devices loopback)
    add_test(NAME softroce.${mode}
             COMMAND ${TW_SOFTROCE_RUN} -s 3 -m 1024 -t 500 -C ${CMAKE_BINARY_DIR}
                     -- ${CMAKE_CURRENT_SOURCE_DIR}/softroce/suite.sh ${mode} ${CMAKE_BINARY_DIR})
    set_tests_properties(softroce.${mode} PROPERTIES ${TW_GUEST_PROPERTIES})
  endforeach()
  # Two rails a rank (ibverbs:rxe0+rxe2 and ibverbs:rxe1+rxe3 on two veth
  # wires), one taken down mid-stream and mid-frame (tests/softroce/suite.sh).
  add_test(NAME softroce.rails
           COMMAND ${TW_SOFTROCE_RUN} -s 3 -m 1024 -t 500 --setup rails -C ${CMAKE_BINARY_DIR}
                   -- ${CMAKE_CURRENT_SOURCE_DIR}/softroce/suite.sh rails ${CMAKE_BINARY_DIR})
  set_tests_properties(softroce.rails PROPERTIES ${TW_GUEST_PROPERTIES})
  # Two guests, two kernels, one rxe device each on an emulated wire: the
  # multi-rank tests with their ranks split between the guests, and the
  # benchmarks across them (tests/softroce/two-guests.sh).
  add_test(NAME softroce.two-guests
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/softroce/two-guests.sh ${TW_SOFTROCE_RUN} ${CMAKE_BINARY_DIR})
  set_tests_properties(softroce.two-guests PROPERTIES ${TW_GUEST_PROPERTIES})
  # The harness's own failure paths, on the host.
  add_test(NAME softroce.harness.no_kernel
           COMMAND ${CMAKE_COMMAND} -E env TW_SOFTROCE_KERNEL=/nonexistent/vmlinuz-0.0 ${TW_SOFTROCE_RUN} true)
  set_tests_properties(softroce.harness.no_kernel PROPERTIES LABELS "harness;host"
                       PASS_REGULAR_EXPRESSION "no kernel with rdma_rxe found")
  add_test(NAME softroce.harness.timeout COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/softroce/expect-timeout.sh ${TW_SOFTROCE_RUN})
  set_tests_properties(softroce.harness.timeout PROPERTIES LABELS "harness;host" TIMEOUT 120)
endif()

if(NOT TW_TSAN_THREADS_ONLY)
  add_executable(tw_tests_compositor test_compositor.cpp test_depth24.cpp)
  target_link_libraries(tw_tests_compositor PRIVATE tilewire::compositor GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_compositor LABELS compositor)

  # The adversarial search against the error bounds (docs/ACCURACY.md).
  add_executable(tw_tests_error_bounds test_error_bounds.cpp)
  target_link_libraries(tw_tests_error_bounds PRIVATE tilewire::compositor GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_error_bounds LABELS compositor)
endif()

# tw-run stops every rank's process group, also what a failed rank left;
# every program refuses a bad argument naming the flag, value and range.
if(NOT TW_SANITIZE)
  add_test(NAME tools.bad_arguments COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/bad-arguments.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(tools.bad_arguments PROPERTIES LABELS "tools;host" TIMEOUT 120)
  add_test(NAME tools.tw_run_groups COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/tw-run-groups.sh $<TARGET_FILE:tw-run>)
  set_tests_properties(tools.tw_run_groups PROPERTIES LABELS "tools;host" TIMEOUT 120)
endif()

# The example runs for real, two ranks under tw-run.
add_test(NAME example.tile_stream COMMAND $<TARGET_FILE:tw-run> -n 2 --timeout 60 $<TARGET_FILE:tile_stream> 200)
set_tests_properties(example.tile_stream PROPERTIES LABELS "threads;host" PROCESSORS 2)

# The ping-pong benchmarks' protocols run to the end (a lost message or a
# credit never returned times out and fails): the channel mode with an idle
# peer on each side's queue, and the UCX peer where it was built. Functional
# only: a few hundred iterations, no figure is checked.
if(TW_BUILD_BENCH)
  add_test(NAME bench.tw_pingpong_channel
           COMMAND sh -c "'$<TARGET_FILE:tw-run>' -n 3 --timeout 60 '$<TARGET_FILE:tw-pingpong>' -d shm --channel --idle-peers -a -n 200 && '$<TARGET_FILE:tw-run>' -n 2 --timeout 60 '$<TARGET_FILE:tw-pingpong>' -d shm --channel --bw -s 65536 -n 500")
  set_tests_properties(bench.tw_pingpong_channel PROPERTIES LABELS "bench;host" TIMEOUT 150 PROCESSORS 2)
  if(TW_WITH_UCX)
    add_test(NAME bench.ucx_pingpong
             COMMAND sh -c "for m in '-a -n 200' '--bw -s 1048576 -n 50' '--bw --touch -s 1048576 -n 50' '-s 64 -n 200 --server 127.0.0.1' '--beside shm -s 4096 -n 3000'; do '$<TARGET_FILE:tw-run>' -n 2 --timeout 60 '$<TARGET_FILE:ucx_pingpong>' $m || exit 1; done")
    set_tests_properties(bench.ucx_pingpong PROPERTIES LABELS "bench;host" TIMEOUT 300 PROCESSORS 2
                         ENVIRONMENT "UCX_TLS=tcp,sm,self")
  endif()
endif()

# The benchmark report (bench/report/): its reading and tables on recorded outputs, and a --smoke
# run (one launch, a few iterations) whose report must have every section,
# figure command and plot: the benchmarks and the report still fit together.
# Figures are the benchmarks' business, not the suite's (python3 -m bench.report --quick).
# Every docs/*.md "Heading" reference in the tree names a heading that exists.
if(NOT TW_SANITIZE)
  add_test(NAME docs.references COMMAND ${PROJECT_SOURCE_DIR}/tools/check/doc-refs ${PROJECT_SOURCE_DIR})
  set_tests_properties(docs.references PROPERTIES LABELS "docs;host" TIMEOUT 60)
  # The knob tables, their readers and the README's tables agree
  # (tools/check/knobs; tools/update-readme-knobs rewrites the README's).
  add_test(NAME docs.knobs COMMAND ${PROJECT_SOURCE_DIR}/tools/check/knobs $<TARGET_FILE:tw-info> ${PROJECT_SOURCE_DIR})
  set_tests_properties(docs.knobs PROPERTIES LABELS "docs;host" TIMEOUT 60)
  # No include reaches up a layer (tools/check/layers).
  add_test(NAME tree.layers COMMAND ${PROJECT_SOURCE_DIR}/tools/check/layers ${PROJECT_SOURCE_DIR})
  set_tests_properties(tree.layers PROPERTIES LABELS "style;host" TIMEOUT 60)
endif()
if(NOT TW_SANITIZE)
  # The report is a package run from the repository's root (python3 -m bench.report).
  add_test(NAME report.parsing COMMAND /usr/bin/python3 -m unittest tests/report/test_report.py
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(report.parsing PROPERTIES LABELS "report;host" TIMEOUT 60)
endif()
if(TW_BUILD_BENCH)
  add_test(NAME report.smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/check_quick.py ${PROJECT_SOURCE_DIR}
                                     ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/report-smoke)
  set_tests_properties(report.smoke PROPERTIES LABELS "report;bench;host" TIMEOUT 900 PROCESSORS 2)
endif()

add_executable(tw_tests_barrier test_barrier.cpp)
target_link_libraries(tw_tests_barrier PRIVATE tw_test_support tilewire::barrier tilewire::routing GTest::gtest_main tw_build_flags)
tw_gtest(tw_tests_barrier LABELS barrier threads RANKS)

if(NOT TW_TSAN_THREADS_ONLY)
  add_executable(tw_tests_routing test_routing.cpp test_candidate_search.cpp)
  target_link_libraries(tw_tests_routing PRIVATE tilewire::routing GTest::gtest_main tw_build_flags)
  target_include_directories(tw_tests_routing PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
    ${PROJECT_SOURCE_DIR}/routing/src)
  tw_gtest(tw_tests_routing LABELS routing)

  # The stage engine's frame plan, a pure function (internal to pipeline/).
  add_executable(tw_tests_frame_plan test_frame_plan.cpp ${PROJECT_SOURCE_DIR}/pipeline/src/frame_plan.cpp)
  target_include_directories(tw_tests_frame_plan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/pipeline/src)
  target_link_libraries(tw_tests_frame_plan PRIVATE tilewire::routing GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_frame_plan LABELS pipeline)
endif()

add_executable(tw_tests_pipeline test_pipeline.cpp test_pipeline_depth24.cpp test_pipeline_declare.cpp test_pipeline_predict.cpp
                                 test_pipeline_user_operator.cpp test_pipeline_images.cpp test_liveness.cpp)
target_link_libraries(tw_tests_pipeline PRIVATE tw_test_support tilewire::pipeline GTest::gtest_main tw_build_flags)
tw_gtest(tw_tests_pipeline LABELS pipeline threads RANKS)

# Whole frames against float64 on every scene through the frame API, forked
# ranks on shm: tw-accuracy --frame exits non-zero when an error exceeds its
# bound, a depth pixel differs or over and under disagree beyond theirs.
if(TW_BUILD_BENCH)
  add_test(NAME accuracy.frame
           COMMAND $<TARGET_FILE:tw-accuracy> --frame --ranks 2,4,8 --hard-ranks 8 -W 160 -H 96
                   --frames 2 --min-seconds 0 --rounds 1)
  set_tests_properties(accuracy.frame PROPERTIES LABELS "pipeline;host" TIMEOUT 300 PROCESSORS 2)
endif()

# The frame-API example and the demo run for real (4 ranks on shm).
add_test(NAME example.composite_image
         COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 60 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/composite_image.png)
set_tests_properties(example.composite_image PROPERTIES LABELS "threads;host" PROCESSORS 2)
# The image relay: the server from a client's side, its sink, its codecs.
if(TARGET tw_relay)
  add_executable(tw_tests_relay test_relay.cpp)
  target_link_libraries(tw_tests_relay PRIVATE tilewire::relay Boost::headers nlohmann_json::nlohmann_json GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_relay LABELS relay threads)
endif()
# ... and in a real browser: headless Chromium on tw-demo --serve (not under
# the sanitizers, whose demo is too slow to watch). Screenshot in relay-browser/.
if(TARGET tw_relay AND NOT TW_SANITIZE)
  add_test(NAME relay.browser
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/relay/browser_test.py
                   $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo> ${CMAKE_CURRENT_BINARY_DIR}/relay-browser)
  set_tests_properties(relay.browser PROPERTIES LABELS "relay;host" TIMEOUT 400 PROCESSORS 2)
  add_test(NAME relay.stalled_viewer
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/relay/stalled_viewer_test.py
                   $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
  set_tests_properties(relay.stalled_viewer PROPERTIES LABELS "relay;host" TIMEOUT 400 PROCESSORS 2)
  # A live session keeps a ring of its last frames' PNGs, not a disk's worth.
  add_test(NAME demo.live_keeps_a_ring
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/live-demo-keeps.sh $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
  set_tests_properties(demo.live_keeps_a_ring PROPERTIES LABELS "relay;host" TIMEOUT 180 PROCESSORS 2)
endif()

add_test(NAME example.custom_operators
         COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:custom_operators> ${CMAKE_CURRENT_BINARY_DIR}/custom_operators)
set_tests_properties(example.custom_operators PROPERTIES LABELS "threads;host" TIMEOUT 180 PROCESSORS 2)
# Exit status and every display's PNG of the last frame.
add_test(NAME demo.tw_demo_wall
         COMMAND sh -c "rm -rf \"$1\" && \"$2\" -n 4 --timeout 120 \"$3\" --size 320x240 --voxels 48 --frames 2 --mode iso --displays 2x2 --out \"$1\" && for d in 0 1 2 3; do test -s \"$1/frame-0001-d$d.png\" || { echo \"no $1/frame-0001-d$d.png\"; exit 1; }; done"
                 sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-test $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
set_tests_properties(demo.tw_demo_wall PROPERTIES LABELS "threads;host" TIMEOUT 300 PROCESSORS 2)
# The demo with every brick's footprint predicted from the camera (no
# exchange) writes the exchanged run's frames, byte for byte.
add_test(NAME demo.tw_demo_predicted
         COMMAND sh -c "rm -rf \"$1\" \"$2\" && \"$3\" -n 4 --timeout 120 \"$4\" --size 320x240 --voxels 48 --frames 2 --out \"$1\" && \"$3\" -n 4 --timeout 120 \"$4\" --size 320x240 --voxels 48 --frames 2 --predict --out \"$2\" && cmp \"$1/frame-0000.png\" \"$2/frame-0000.png\" && cmp \"$1/frame-0001.png\" \"$2/frame-0001.png\""
                 sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-exchanged ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-predicted
                 $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo>)
set_tests_properties(demo.tw_demo_predicted PROPERTIES LABELS "threads;host" TIMEOUT 300 PROCESSORS 2)

# The installed package as a renderer's build sees it: install to a prefix,
# build an out-of-tree program through find_package and through pkg-config,
# run both on two ranks (exit status, a pixel checked). Not in sanitizer
# builds: their libraries need the sanitizer's runtime in the consumer too.
if(TW_SANITIZE STREQUAL "")
  add_test(NAME install.consumers
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/consumer)
  set_tests_properties(install.consumers PROPERTIES LABELS "install;host" TIMEOUT 300 PROCESSORS 2)
endif()

# IceT's own regression tests (the 14 that need no OpenGL) over Open MPI at
# 4 processes, from IceT's build (tools/setup --tests builds it from
# ../shared/icet): the suite we did not write, the baseline an IceT
# communicator on tilewire will be held to. Its ctest runs each under
# mpirun with IceT's own arguments.
if(IceT_FOUND AND NOT TW_SANITIZE)
  get_filename_component(TW_ICET_BUILD_DIR "${IceT_DIR}" DIRECTORY)
  set(TW_ICET_TESTS "BackgroundCorrect|CompressionSize|FloatingViewport|ImageConvert|Interlace|MaxImageSplit|OddImageSizes|OddProcessCounts|PreRender|RadixkrUnitTests|RadixkUnitTests|RenderEmpty|SimpleTiming|SparseImageCopy")
  add_test(NAME icet.suite_mpi
           COMMAND ${CMAKE_CTEST_COMMAND} --test-dir ${TW_ICET_BUILD_DIR} -R "^IceT(${TW_ICET_TESTS})$"
                   --output-on-failure --no-tests=error)
  set_tests_properties(icet.suite_mpi PROPERTIES LABELS "icet;host" TIMEOUT 600 PROCESSORS 2
                       ENVIRONMENT "OMPI_MCA_mpi_yield_when_idle=1")
endif()

# tw-model's arithmetic, its readers and its fit, and the program itself.
if(NOT TW_TSAN_THREADS_ONLY)
  add_executable(tw_tests_model test_frame_model.cpp)
  target_link_libraries(tw_tests_model PRIVATE tilewire::model GTest::gtest_main tw_build_flags)
  tw_gtest(tw_tests_model LABELS model)
endif()
if(TARGET tw-model)
  add_test(NAME model.tw_model COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/model_cli.sh $<TARGET_FILE:tw-model>)
  set_tests_properties(model.tw_model PROPERTIES LABELS "model;host" TIMEOUT 120)
  # The demo's first frame's layout, written and read back by tw-model.
  add_test(NAME model.demo_layout
           COMMAND sh -c "rm -rf \"$1\" && \"$2\" -n 4 --timeout 120 \"$3\" --size 320x240 --voxels 48 --frames 1 --displays 2x2 --out \"$1\" --layout-out \"$1/layout.json\" && \"$4\" --layout \"$1/layout.json\" --json > \"$1/model.json\" && grep -q '\"ranks\":4' \"$1/model.json\" && grep -q '\"peers_max\"' \"$1/model.json\""
                   sh ${CMAKE_CURRENT_BINARY_DIR}/tw-demo-layout $<TARGET_FILE:tw-run> $<TARGET_FILE:tw-demo> $<TARGET_FILE:tw-model>)
  set_tests_properties(model.demo_layout PROPERTIES LABELS "model;host" TIMEOUT 300 PROCESSORS 2)
endif()

# The C interface from C, on three ranks (exit status and pixels checked).
add_executable(tw_test_capi capi/test_capi.c)
tw_c_program(tw_test_capi)
target_link_libraries(tw_test_capi PRIVATE tilewire::c m tw_build_flags)
add_test(NAME capi.c COMMAND $<TARGET_FILE:tw-run> -n 3 --timeout 120 $<TARGET_FILE:tw_test_capi>)
set_tests_properties(capi.c PROPERTIES LABELS "capi;threads;host" TIMEOUT 180 PROCESSORS 2)
# The example programs of the C interface: C, and Python through ctypes
# (Debian's python3 with numpy; not in sanitizer builds, whose runtime
# would have to be preloaded into the interpreter).
add_test(NAME capi.example_c COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:composite_c>)
set_tests_properties(capi.example_c PROPERTIES LABELS "capi;threads;host" TIMEOUT 180 PROCESSORS 2)
if(TARGET composite_fortran)
  add_test(NAME capi.example_fortran COMMAND $<TARGET_FILE:tw-run> -n 4 --timeout 120 $<TARGET_FILE:composite_fortran>)
  set_tests_properties(capi.example_fortran PROPERTIES LABELS "capi;threads;host" TIMEOUT 180 PROCESSORS 2)
endif()
if(NOT TW_SANITIZE)
  add_test(NAME capi.python
           COMMAND ${CMAKE_COMMAND} -E env TILEWIRE_C_LIB=$<TARGET_FILE:tilewire_c>
                   $<TARGET_FILE:tw-run> -n 3 --timeout 120 /usr/bin/python3
                   ${PROJECT_SOURCE_DIR}/examples/python/composite.py)
  set_tests_properties(capi.python PROPERTIES LABELS "capi;host" TIMEOUT 180 PROCESSORS 2)
endif()

# Launchers with no TW_* variable: Open MPI's mpirun (the root through
# PMIx), srun's variables, and an MPI program over its own communicators
# (tilewire::mpi). Not in sanitizer builds: Open MPI's own allocations are
# not the sanitizers' business.
if(NOT TW_SANITIZE)
  set(TW_LAUNCH ${CMAKE_CURRENT_SOURCE_DIR}/launchers/launch.sh)
  add_test(NAME launch.slurm_variables
           COMMAND ${TW_LAUNCH} slurm 3 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/launch-slurm.png)
  set_tests_properties(launch.slurm_variables PROPERTIES LABELS "launch;host" TIMEOUT 180 PROCESSORS 2)
  if(TW_WITH_PMIX AND TW_WITH_MPI)
    add_test(NAME launch.mpirun_without_tw
             COMMAND ${TW_LAUNCH} mpirun 3 $<TARGET_FILE:composite_image> ${CMAKE_CURRENT_BINARY_DIR}/launch-mpirun.png)
    add_test(NAME launch.mpirun_c_example COMMAND ${TW_LAUNCH} mpirun 2 $<TARGET_FILE:composite_c>)
    set_tests_properties(launch.mpirun_without_tw launch.mpirun_c_example PROPERTIES LABELS "launch;host" TIMEOUT 180
                         PROCESSORS 2)
  endif()
  if(TARGET mpi_composite)
    add_test(NAME launch.mpi_communicators COMMAND ${TW_LAUNCH} mpirun 4 $<TARGET_FILE:mpi_composite>)
    # The C interface over communicators (tw_context_open_mpi).
    add_executable(tw_test_capi_mpi capi/test_capi_mpi.c)
    tw_c_program(tw_test_capi_mpi)
    target_link_libraries(tw_test_capi_mpi PRIVATE tilewire::c MPI::MPI_C m tw_build_flags)
    add_test(NAME launch.capi_mpi_communicators COMMAND ${TW_LAUNCH} mpirun 4 $<TARGET_FILE:tw_test_capi_mpi>)
    set_tests_properties(launch.mpi_communicators launch.capi_mpi_communicators PROPERTIES LABELS "launch;capi;host"
                         TIMEOUT 180 PROCESSORS 2)
  endif()
endif()
