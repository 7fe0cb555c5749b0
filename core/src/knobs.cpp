// The knob table and its strict parser. Defaults are explained where they are
// used (one line each) and measured in docs/PERFORMANCE.md.
#include "tilewire/core/knobs.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include "tilewire/core/error.hpp"

extern char** environ;

namespace tw::core {
namespace {

constexpr std::uint64_t kInt32Max = 0x7fff'ffff;
// A spin of seconds is no spin: a wait that spins or yields longer than a
// frame takes holds a core for nothing (and a value of minutes stalled runs
// for minutes).
constexpr std::uint64_t kMaxSpin_ns = 100'000'000ULL;     // 100 ms
constexpr std::uint64_t kMaxYield_ns = 1'000'000'000ULL;  // 1 s

// clang-format off
constexpr Knob kKnobs[] = {
  // Transport (verbs/).
  {"TW_TRANSPORT", KnobKind::text, 0, 0, {}, "auto", "verbs",
   "transport URI when a program gives none: shm, ibverbs:<dev>[:<port>[:<gid>]], auto"},
  {"TW_SPIN_NS", KnobKind::count, 0, kMaxSpin_ns, {}, "20000, or 0 when the host's ranks outnumber its CPUs", "verbs",
   "busy-poll time of a wait before it yields its core"},
  {"TW_YIELD_NS", KnobKind::count, 0, kMaxYield_ns, {}, "1000000", "verbs (shm)",
   "time a shm wait yields its core between polls before it sleeps on its eventfd"},
  {"TW_SHM_ARENA_BYTES", KnobKind::bytes, 1ULL << 20, 1ULL << 46, {}, "8g", "verbs (shm)",
   "address space reserved per rank for shm memory (pages cost nothing until touched)"},
  {"TW_BOOTSTRAP_TIMEOUT_MS", KnobKind::count, 1, 86'400'000, {}, "60000", "verbs (bootstrap)",
   "deadline of each bootstrap step (join, each exchange)"},
  // Launcher (tw-run sets these; mpirun, PMI and srun have their own).
  {"TW_RANK", KnobKind::count, 0, kInt32Max - 1, {}, "from the launcher, else 0", "verbs (bootstrap)",
   "this process's rank"},
  {"TW_SIZE", KnobKind::count, 1, kInt32Max, {}, "from the launcher, else 1", "verbs (bootstrap)",
   "number of ranks in the job"},
  {"TW_ROOT", KnobKind::text, 0, 0, {}, "none (needed when size > 1)", "verbs (bootstrap)",
   "host:port of rank 0's rendezvous"},
  {"TW_JOB_KEY", KnobKind::text, 0, 0, {}, "port-<TW_ROOT port>", "verbs (bootstrap, shm)",
   "shared by the ranks of one job; a process with another key is refused"},
  {"TW_LOCAL_SIZE", KnobKind::count, 1, kInt32Max, {}, "from the launcher, else unknown", "verbs, barrier",
   "ranks of this job on this host (more than CPUs: waits do not spin, one barrier level per host)"},
  {"TW_LOCAL_RANK", KnobKind::count, 0, kInt32Max - 1, {}, "set by tw-run", "tools",
   "this rank's index among the ranks on this host"},
  {"TW_BINDING", KnobKind::text, 0, 0, {}, "set by tw-run", "bench",
   "the core binding tw-run applied, printed by the benchmarks"},
  {"TW_BENCH_PAUSES", KnobKind::count, 0, 64, {}, "chosen per run", "bench (latency loops)",
   "pause instructions between two polls of the latency benchmarks' receive loop; unset, each "
   "latency run tries 1, 2 and 3 and keeps the fastest (bandwidth loops: 2)"},
  // Barrier.
  {"TW_BARRIER_SEGMENT_BYTES", KnobKind::bytes, 1, 1ULL << 30, {}, "8192", "barrier",
   "the tree barrier's table goes down in segments of this size, each forwarded as it arrives"},
  {"TW_BARRIER_GROUP", KnobKind::count, 1, kInt32Max, {}, "the host's ranks when oversubscribed, else 1", "barrier",
   "ranks per flat group under one leader in the tree barrier (rank 0's value is the job's)"},
  {"TW_EXCHANGE", KnobKind::choice, 0, 0, "tree|dissemination", "the exchange model's pick for N and the transport", "barrier",
   "the frame's record exchange (rank 0's value is the job's)"},
  // Compositor.
  {"TW_KERNEL_LEVEL", KnobKind::choice, 0, 0, "scalar|avx2|avx512bw", "widest the CPU has; avx2 on AMD", "compositor, routing",
   "SIMD level of the RGBA8 kernels and the router's candidate search (capped at what the CPU supports)"},
  // Pipeline.
  {"TW_MAX_PEERS", KnobKind::count, 1, kInt32Max, {}, "256 (at most the job's other ranks)", "pipeline",
   "peers a rank's stage engine may hold connections to at once (sizes its completion queue)"},
  {"TW_IDLE_FRAMES", KnobKind::count, 0, kInt32Max, {}, "16", "pipeline",
   "frames a connected pair no route needs stays open before both ends close it"},
  {"TW_RING_BUDGET", KnobKind::bytes, 4096, 1ULL << 40, {}, "256 MiB", "pipeline",
   "most a rank's receive pool holds (grants halved to fit; at least a slot a peer), and the staging its links aim to hold"},
  {"TW_THREADS", KnobKind::count, 1, 256, {}, "the rank's CPUs, shared among the host's ranks; 1 when unknown or oversubscribed", "pipeline",
   "threads a rank composites on (the progress loop is one of them)"},
  {"TW_PACKET_BYTES", KnobKind::bytes, 64, 64ULL << 20, {}, "65536", "pipeline",
   "pipeline packet payload (whole tile rows per packet)"},
  // Tests.
  {"TW_TEST_SPLIT", KnobKind::text, 0, 0, {}, "unset (every rank on this host)", "tests",
   "i/h: this is host i of h running the same tests; its jobs fork the ranks r with r % h == i"},
  {"TW_TEST_ROOT", KnobKind::text, 0, 0, {}, "unset", "tests",
   "host:port of rank 0's root in a split test run (each job takes the next port)"},
  {"TW_TEST_TRANSPORT", KnobKind::text, 0, 0, {}, "shm", "tests",
   "transport URIs of the multi-process tests, comma-separated, rank r takes entry r % count"},
  {"TW_TEST_SCALE", KnobKind::real, 0, 1000, {}, "1", "tests",
   "scales the tests' iteration counts (the soft-RoCE guest runs at 0.01)"},
};
// clang-format on

const char* raw(std::string_view name) {
  warn_unknown_knobs_once();
  const std::string n(name);
  const char* v = std::getenv(n.c_str());
  return v != nullptr && *v != '\0' ? v : nullptr;
}

[[noreturn]] void refuse(const Knob& k, const char* value, std::string_view expected) {
  throw Error(std::string(k.name) + "='" + value + "': expected " + std::string(expected) + " (" +
              std::string(k.help) + ")");
}

std::string range_text(const Knob& k, std::string_view what) {
  return std::string(what) + " in " + std::to_string(k.min) + ".." + std::to_string(k.max);
}

std::uint64_t parse_count(const Knob& k, const char* v) {
  const char* end = v + std::strlen(v);
  const std::string_view what =
      k.kind == KnobKind::bytes ? "a byte count (digits, then k, m or g)" : "a decimal count";
  std::uint64_t n = 0;
  auto [p, ec] = std::from_chars(v, end, n);
  if (ec != std::errc{} || p == v) refuse(k, v, range_text(k, what));
  if (k.kind == KnobKind::bytes && p != end && p + 1 == end) {
    int shift = 0;
    switch (*p) {
      case 'k':
      case 'K':
        shift = 10;
        break;
      case 'm':
      case 'M':
        shift = 20;
        break;
      case 'g':
      case 'G':
        shift = 30;
        break;
      default:
        refuse(k, v, range_text(k, what));
    }
    if (n > (UINT64_MAX >> shift)) refuse(k, v, range_text(k, what));
    n <<= shift;
    ++p;
  }
  if (p != end || n < k.min || n > k.max) refuse(k, v, range_text(k, what));
  return n;
}

bool is_choice(const Knob& k, std::string_view v) {
  std::string_view rest = k.choices;
  while (!rest.empty()) {
    const auto bar = rest.find('|');
    if (rest.substr(0, bar) == v) return true;
    if (bar == std::string_view::npos) break;
    rest.remove_prefix(bar + 1);
  }
  return false;
}

// Checks a value against its entry; returns what was expected, or "".
std::string check(const Knob& k, const char* v) {
  try {
    switch (k.kind) {
      case KnobKind::count:
      case KnobKind::bytes:
        parse_count(k, v);
        break;
      case KnobKind::real:
        (void)knob_real(k.name);
        break;
      case KnobKind::choice:
      case KnobKind::text:
        (void)knob_text(k.name);
        break;
    }
  } catch (const Error& e) {
    // The message is "NAME='value': expected ... (help)": keep the middle.
    std::string_view m(e.what());
    const auto from = m.find("expected");
    const auto to = m.rfind(" (");
    return std::string(
        m.substr(from, to == std::string_view::npos || to < from ? m.npos : to - from));
  }
  return {};
}

}  // namespace

std::span<const Knob> knobs() noexcept {
  return kKnobs;
}

const Knob& knob(std::string_view name) {
  for (const Knob& k : kKnobs)
    if (k.name == name) return k;
  throw Error("knob " + std::string(name) +
              " is not in tilewire's knob table (core/src/knobs.cpp)");
}

namespace {
// The entry of `name`, which must be of kind `a` or `b` (a reader asking
// for the wrong kind is a programming error).
const Knob& knob_of_kind(std::string_view name, KnobKind a, KnobKind b, const char* what) {
  const Knob& k = knob(name);
  if (k.kind != a && k.kind != b) throw Error("knob " + std::string(name) + " is not " + what);
  return k;
}
}  // namespace

std::optional<std::uint64_t> knob_count(std::string_view name) {
  const Knob& k = knob_of_kind(name, KnobKind::count, KnobKind::bytes, "a count");
  const char* v = raw(name);
  if (v == nullptr) return std::nullopt;
  return parse_count(k, v);
}

std::optional<double> knob_real(std::string_view name) {
  const Knob& k = knob_of_kind(name, KnobKind::real, KnobKind::real, "a number");
  const char* v = raw(name);
  if (v == nullptr) return std::nullopt;
  char* end = nullptr;
  const double d = std::strtod(v, &end);
  if (end == v || *end != '\0' || !(d >= static_cast<double>(k.min)) ||
      !(d <= static_cast<double>(k.max)))
    refuse(k, v, range_text(k, "a decimal number"));
  return d;
}

std::optional<std::string> knob_text(std::string_view name) {
  const Knob& k = knob_of_kind(name, KnobKind::choice, KnobKind::text, "text");
  const char* v = raw(name);
  if (v == nullptr) return std::nullopt;
  if (k.kind == KnobKind::choice && !is_choice(k, v))
    refuse(k, v, "one of " + std::string(k.choices));
  return std::string(v);
}

std::vector<KnobState> knob_states() {
  std::vector<KnobState> out;
  for (const Knob& k : kKnobs) {
    KnobState s;
    s.knob = &k;
    if (const char* v = raw(k.name)) {
      s.value = v;
      const std::string why = check(k, v);
      s.source = why.empty() ? "environment" : "INVALID: " + why;
    } else {
      s.value = std::string(k.fallback);
      s.source = "default";
    }
    out.push_back(std::move(s));
  }
  return out;
}

namespace {

// Edits (insert, delete, replace) from a to b, for "did you mean".
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

std::string unknown_knob_warning(std::string_view name) {
  std::string_view closest;
  std::size_t best = 3;  // at most two edits away
  for (const Knob& k : kKnobs)
    if (const std::size_t d = edit_distance(name, k.name); d < best) best = d, closest = k.name;
  std::string out = "tilewire: " + std::string(name) + " is set, but tilewire has no such variable";
  out +=
      closest.empty() ? " (tw-info lists them)" : " (did you mean " + std::string(closest) + "?)";
  return out;
}

void warn_unknown_knobs_once() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (const std::string& u : unknown_knobs())
      std::fprintf(stderr, "%s\n", unknown_knob_warning(u).c_str());
  });
}

std::vector<std::string> unknown_knobs() {
  std::vector<std::string> out;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string_view kv(*e);
    if (!kv.starts_with("TW_")) continue;
    const std::string_view name = kv.substr(0, kv.find('='));
    bool known = false;
    for (const Knob& k : kKnobs)
      known = known || k.name == name;
    // The soft-RoCE harness, the fuzz runner and the test scripts have
    // variables of their own.
    if (!known && !name.starts_with("TW_SOFTROCE_") && !name.starts_with("TW_GUEST_") &&
        !name.starts_with("TW_FUZZ_") && !name.starts_with("TW_TEST_RAIL_") &&
        name != "TW_MODEL_IN_GUEST")
      out.emplace_back(name);
  }
  return out;
}

}  // namespace tw::core
