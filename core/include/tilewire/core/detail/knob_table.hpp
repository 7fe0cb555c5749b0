// The library's knob table: every TW_* variable the library reads, with its
// kind, range, default, reader and help. The one place each default is
// stated: the readers take theirs from here by name (core::knob_default),
// tw-info prints it, and the README's knob table is generated from tw-info
// (tools/update-readme-knobs; ctest -R docs.knobs checks both). The tools',
// benchmarks' and tests' own variables are in their table
// (support/program_knobs.cpp). Include tilewire/core/knobs.hpp, not this.
#pragma once

#include <cstdint>

#include "tilewire/core/knob.hpp"

namespace tw::core::detail {

inline constexpr std::uint64_t kInt32Max = 0x7fff'ffff;
// A spin of seconds is no spin: a wait that spins or yields longer than a
// frame takes holds a core for nothing (and a value of minutes stalled runs
// for minutes).
inline constexpr std::uint64_t kMaxSpin_ns = 100'000'000ULL;     // 100 ms
inline constexpr std::uint64_t kMaxYield_ns = 1'000'000'000ULL;  // 1 s

// {name, kind, min, max, default (kNoDefault: see `fallback`), choices,
//  fallback (what applies besides or instead of the default), reader, help}
// clang-format off
inline constexpr Knob kLibraryKnobs[] = {
  // Transport (verbs/).
  {"TW_TRANSPORT", KnobKind::text, 0, 0, kNoDefault, {}, "auto", "verbs",
   "transport URI when a program gives none: shm, ibverbs:DEV[:PORT[:GID]], ibverbs:A+B, auto"},
  {"TW_SPIN_NS", KnobKind::count, 0, kMaxSpin_ns, 20'000, {}, "or 0 when the host's ranks outnumber its CPUs", "verbs",
   "busy-poll time of a wait before it yields its core, in ns (at most 100 ms: a spin of seconds is no spin)"},
  {"TW_YIELD_NS", KnobKind::count, 0, kMaxYield_ns, 1'000'000, {}, {}, "verbs (shm)",
   "shm: time a wait yields its core between polls before it sleeps on its eventfd, in ns (at most 1 s)"},
  {"TW_SHM_ARENA_BYTES", KnobKind::bytes, 1ULL << 20, 1ULL << 46, 8ULL << 30, {}, {}, "verbs (shm)",
   "address space reserved per rank for shm memory (pages cost nothing until touched)"},
  // The job (verbs/job/).
  {"TW_BOOTSTRAP_TIMEOUT_MS", KnobKind::count, 1, 86'400'000, 60'000, {}, {}, "job (bootstrap)",
   "deadline of each bootstrap step (join, each exchange), in ms"},
  // Launcher (tw-run sets these; mpirun, PMI and srun have their own, read too).
  {"TW_RANK", KnobKind::count, 0, kInt32Max - 1, kNoDefault, {}, "from the launcher, else 0", "job (bootstrap)",
   "this process's rank"},
  {"TW_SIZE", KnobKind::count, 1, kInt32Max, kNoDefault, {}, "from the launcher, else 1", "job (bootstrap)",
   "number of ranks in the job"},
  {"TW_ROOT", KnobKind::text, 0, 0, kNoDefault, {}, "from the launcher (PMIx, Slurm), else none (needed when size > 1)", "job (bootstrap)",
   "host:port of rank 0's rendezvous"},
  {"TW_JOB_KEY", KnobKind::text, 0, 0, kNoDefault, {}, "port-P, P the port of TW_ROOT", "job (bootstrap), verbs (shm)",
   "shared by the ranks of one job; a process with another key is refused"},
  {"TW_LOCAL_SIZE", KnobKind::count, 1, kInt32Max, kNoDefault, {}, "from the launcher, else unknown", "verbs, barrier, pipeline",
   "ranks of this job on this host (more than CPUs: waits do not spin, one barrier level per host)"},
  {"TW_LOCAL_RANK", KnobKind::count, 0, kInt32Max - 1, kNoDefault, {}, "set by tw-run", "the program tw-run starts",
   "this rank's index among the ranks on this host (tilewire itself reads TW_LOCAL_SIZE)"},
  {"TW_BINDING", KnobKind::text, 0, 0, kNoDefault, {}, "set by tw-run", "bench",
   "the core binding tw-run applied, printed by the benchmarks"},
  // Barrier.
  {"TW_BARRIER_SEGMENT_BYTES", KnobKind::bytes, 1, 1ULL << 30, 8192, {}, {}, "barrier",
   "tree barrier: the table goes down in segments of this size, each forwarded as it arrives"},
  {"TW_BARRIER_GROUP", KnobKind::count, 1, kInt32Max, kNoDefault, {}, "the host's ranks when they outnumber its CPUs, else 1", "barrier",
   "tree barrier: ranks per flat group under one leader (rank 0's value is the job's)"},
  {"TW_EXCHANGE", KnobKind::choice, 0, 0, kNoDefault, "tree|dissemination", "the exchange model's pick for N and the transport (the tree on one oversubscribed host, dissemination at scale)", "barrier",
   "the frame's record exchange (rank 0's value is the job's)"},
  // Compositor.
  {"TW_KERNEL_LEVEL", KnobKind::choice, 0, 0, kNoDefault, "scalar|avx2|avx512bw", "widest the CPU has; avx2 on AMD", "compositor, routing",
   "SIMD level of the RGBA8 kernels and the router's candidate search (capped at what the CPU supports)"},
  // Pipeline.
  {"TW_MAX_PEERS", KnobKind::count, 1, kInt32Max, 256, {}, "at most the job's other ranks", "pipeline",
   "peers a rank's stage engine may be connected to at once (pairs connect on demand; sizes its completion queue)"},
  {"TW_IDLE_FRAMES", KnobKind::count, 0, kInt32Max, 16, {}, {}, "pipeline",
   "frames a connected pair no route needs stays open before both ends close it"},
  {"TW_RING_BUDGET", KnobKind::bytes, 4096, 1ULL << 40, 256ULL << 20, {}, {}, "pipeline",
   "the most a rank's receive pool holds (a frame's grants are halved to fit; never fewer slots than TW_MAX_PEERS), "
   "and the staging copies its links aim to hold (links made past it get fewer staging slots, at least 4)"},
  {"TW_THREADS", KnobKind::count, 1, 256, kNoDefault, {}, "the rank's CPUs, shared among the host's ranks; 1 when the launcher does not say or they outnumber the CPUs", "pipeline",
   "threads a rank composites on (the progress loop is one; a large packet's rows are shared out); more than the rank's CPUs is said once"},
  {"TW_PACKET_BYTES", KnobKind::bytes, 64, 64ULL << 20, 65536, {}, {}, "pipeline",
   "pipeline packet payload (whole tile rows per packet)"},
};
// clang-format on

}  // namespace tw::core::detail
