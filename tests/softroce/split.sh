#!/usr/bin/env bash
# One guest's half of the two-guest suite (tests/softroce/two-guests.sh):
#   split.sh HOST BUILD_DIR     # HOST 0 holds the bootstrap root (10.9.0.1)
# Both halves run the same tests in the same order; every multi-rank job
# forks here the ranks r with r % 2 == HOST, so each pair of ranks crosses
# the wire between the two guests' kernels. Small: the emulated wire takes
# milliseconds a round trip. (Tests that kill a rank from its parent need
# every rank on one host: they stay in the one-guest suite.)
set -euo pipefail
host=$1
build=$2
root=10.9.0.1
export TW_TEST_TRANSPORT=ibverbs:${TW_GUEST_RXE0:-rxe0} TW_TEST_SCALE=0.01 GTEST_COLOR=no
# Fixed ports below Linux's ephemeral range (32768-60999): a port in it may
# already be held by an earlier job's connection in this guest (a bind of
# the root then fails with "Address already in use").
export TW_TEST_SPLIT=$host/2 TW_TEST_ROOT=$root:30000
"$build/tests/tw_tests_verbs" --gtest_filter='Transport.*:Channel.*:Rendezvous.BlobsArriveByPeerAndTagInAnyOrder-Transport.KilledPeerIsNamedWithinTheDeadline:Channel.Stress*'
"$build/tests/tw_tests_barrier" --gtest_filter='Ranks/TreeBarrierN.*/1:Ranks/DisseminationExchangeN.*/1'
"$build/tests/tw_tests_pipeline" --gtest_filter='Cases/PipelineEndToEnd.*/n2_*:PipelineFootprint.PeersFollowTheRoutesAndIdlePairsClose:PipelineExchange.*'
unset TW_TEST_SPLIT TW_TEST_ROOT
# The programs users run, one rank in each guest.
job() { env TW_RANK=$host TW_SIZE=2 TW_ROOT=$root:$1 TW_JOB_KEY=two-guests-$1 "${@:2}"; }
job 29001 "$build/bench/tw-pingpong" -d ibverbs:rxe0 -s 8 -n 200 --imm
job 29002 "$build/bench/tw-pingpong" -d ibverbs:rxe0 -s 65536 -n 50 --bw
job 29003 "$build/bench/tw-barrier" -d ibverbs:rxe0 -k 2 -n 50 --warmup 5
job 29004 env TW_TRANSPORT=ibverbs:rxe0 "$build/bench/tw-pipeline" --frames 4 --warmup 1 -W 256 -H 256 --no-floor
echo "two-guest half $host: passed"
