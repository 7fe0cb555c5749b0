// The loopback transport ("loop"): every rank of a job in one process (one
// thread each), joined by an in-process fabric, with faults injected on
// purpose. Channel, barrier and stage-engine protocol tests run on it in
// milliseconds and deterministically; the multi-process tests stay for the
// real backends (shm, ibverbs). A library of the tests (tests/loopback),
// never installed: a program linked with it can open "loop".
//
// Device::open("loop", {rank, job_key}) joins the fabric of `job_key` (made
// on first use). A write is a copy into the peer's memory, then the receive
// completion; the fabric takes one lock per post, and its data path
// allocates (it is a test transport, not a fast one).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace tw::verbs::loopback {

enum class FaultKind : std::uint8_t {
  delay,            // the receive completion becomes visible `delay_ns` late
  drop_completion,  // the data lands, the receive completion never comes
  corrupt,          // the data lands with byte `corrupt_offset` xor-ed by `corrupt_xor`
  kill_sender,      // the sender dies as it posts: nothing lands, every peer sees it lost
};

// A fault applies to messages (write_with_imm and send; plain writes are not
// counted) from `from` to `to` (-1: any), numbered from 0 per (from, to)
// pair: those with index in [nth, nth + count).
struct Fault {
  FaultKind kind = FaultKind::delay;
  int from = -1;
  int to = -1;
  std::uint64_t nth = 0;
  std::uint64_t count = 1;
  std::int64_t delay_ns = 0;
  std::size_t corrupt_offset = 0;  // bytes into the written range
  std::uint8_t corrupt_xor = 0xff;
};

// What the faults did so far.
struct FaultStats {
  std::uint64_t messages = 0;  // messages posted on the fabric
  std::uint64_t delayed = 0;
  std::uint64_t dropped = 0;
  std::uint64_t corrupted = 0;
  std::uint64_t killed = 0;
};

// Adds a fault to the fabric of `job_key` (before or while the ranks run).
void inject(std::string_view job_key, const Fault& fault);
// Kills `rank` now: its posts fail, and every endpoint connected to it gets a
// peer_lost completion (as a shm peer's hang-up, or an RC retry error).
void kill(std::string_view job_key, int rank);
FaultStats stats(std::string_view job_key);
// Forgets the fabric of `job_key` (its faults and counters); devices still
// open keep theirs alive.
void reset(std::string_view job_key);

}  // namespace tw::verbs::loopback
