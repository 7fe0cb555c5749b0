#!/usr/bin/env bash
# The soft-RoCE suite, run inside the guest (tools/softroce-vm/run):
#   suite.sh two-devices BUILD_DIR   # one rank per rxe device, across the veth
#   suite.sh loopback BUILD_DIR      # every rank on rxe0 (rxe's internal loopback)
#   suite.sh rails BUILD_DIR         # two rails a rank (--setup rails), one taken down
# Runs the transport tests against ibverbs with iteration counts scaled down
# for software emulation (about 55x slower SIMD, 40 ms per process start).
set -euo pipefail
mode=$1
build=$2
case "$mode" in
  two-devices) export TW_TEST_TRANSPORT=ibverbs:${TW_GUEST_RXE0:-rxe0},ibverbs:${TW_GUEST_RXE1:-rxe1} ;;
  loopback) export TW_TEST_TRANSPORT=ibverbs:${TW_GUEST_RXE0:-rxe0} ;;
  rails)
    # Rank 0 on rxe0+rxe2, rank 1 on rxe1+rxe3: the pair's first rail is B
    # ((0 + 1) % 2), whose wire the tests take down mid-run.
    export TW_TEST_TRANSPORT=ibverbs:rxe0+rxe2,ibverbs:rxe1+rxe3
    export TW_TEST_RAIL_DOWN="ip link set veth2 down" TW_TEST_RAIL_UP="ip link set veth2 up"
    export TW_TEST_SCALE=0.01 GTEST_COLOR=no
    "$build/tests/tw_tests_verbs" --gtest_filter='Device.*:Transport.*:Channel.*'
    "$build/tests/tw_tests_barrier" --gtest_filter='TreeBarrier.*:DisseminationBarrier.*-TreeBarrier.SegmentedTableForwardedAsItArrives:TreeBarrier.GroupedTreeExchangesAndRankZeroDecides'
    "$build/tests/tw_tests_pipeline" --gtest_filter='Cases/PipelineEndToEnd.*/n2_*:PipelineRails.*:PipelineFootprint.DeclaredFramesConnectDuringTheRender'
    echo "softroce suite ($mode): passed"
    exit 0 ;;
  *) echo "suite.sh: unknown mode $mode" >&2; exit 2 ;;
esac
export TW_TEST_SCALE=0.01 GTEST_COLOR=no
# The device-facing tests: probe, every transport and channel test.
"$build/tests/tw_tests_verbs" --gtest_filter='Probe.*:Device.*:Transport.*:Channel.*'
# The barriers on ibverbs, small N. (rxe reports nothing for a killed rank:
# the killed-rank tests pass through the job's liveness connections.)
"$build/tests/tw_tests_barrier" --gtest_filter='Ranks/TreeBarrierN.*/1:Ranks/TreeBarrierN.*/2:Ranks/DisseminationExchangeN.*/3:DisseminationBarrier.*:TreeBarrier.*:TreeShape.*:ExchangeChoice.*-TreeBarrier.SegmentedTableForwardedAsItArrives:TreeBarrier.GroupedTreeExchangesAndRankZeroDecides'
# The pipeline end to end on ibverbs, small: two and three ranks, the
# integer formats, every operator at N = 3 in rgba8, configs that differ,
# both record exchanges, a declared frame, a predicted layout, what a rank
# holds for the transport, and a killed rank named by every survivor in
# each place it can die (Liveness.*: the detection times are printed). Not
# the silent-pairs count of waited-out slices: under emulation a peer may
# be descheduled for a slice; nor the five jobs of survivors leaving at once
# (a shm teardown race, and minutes under emulation).
"$build/tests/tw_tests_pipeline" --gtest_filter='Cases/PipelineEndToEnd.*/n2_*:Cases/PipelineEndToEnd.*/n3_*_rgba8_d2:PipelineErrors.AConfigThatDiffersIsNamedAtConstruction:PipelineExchange.*:PipelineDeclare.DeclaredFramesAreTheOneCallFramesBitForBit:PipelinePredict.PredictedFramesAreTheExchangedFramesBitForBit:PipelineFootprint.*:Liveness.*-PipelineFootprint.SilentConnectedPairsEndTheFrameWithoutAWait:Liveness.SurvivorsThatLeaveAtOnceStillNameTheKilledRank'
# Device open by name and by auto, with the GID chosen automatically.
"$build/tools/tw-info" --json > /tmp/tw-info.json
grep -q '"available":true' /tmp/tw-info.json || { echo "tw-info sees no RDMA device in the guest" >&2; exit 1; }
grep -q '"auto":"ibverbs:' /tmp/tw-info.json || { echo "auto did not choose ibverbs in the guest:" >&2; cat /tmp/tw-info.json >&2; exit 1; }
echo "softroce suite ($mode): passed"
