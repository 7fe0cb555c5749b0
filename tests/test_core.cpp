// core/: the knob table and its strict parser, the clock and deadlines.
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "tilewire/core/atomic_file.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::core {
namespace {

// Sets a variable for one scope and puts back what was there.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    had_ = std::getenv(name) != nullptr;
    ::setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (had_)
      ::setenv(name_.c_str(), old_.c_str(), 1);
    else
      ::unsetenv(name_.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::string name_, old_;
  bool had_ = false;
};

// The error names the variable and its value, and says what it accepts.
void expect_refused(const char* name, const char* value, const std::string& expected) {
  ScopedEnv e(name, value);
  try {
    (void)knob_count(name);
    FAIL() << name << "=" << value << " was accepted";
  } catch (const Error& err) {
    const std::string m = err.what();
    EXPECT_NE(m.find(std::string(name) + "='" + value + "'"), std::string::npos) << m;
    EXPECT_NE(m.find(expected), std::string::npos) << m;
  }
}

TEST(Knobs, CountsAreStrict) {
  expect_refused("TW_SPIN_NS", "-5", "a decimal count in 0..");
  expect_refused("TW_SPIN_NS", "abc", "a decimal count");
  expect_refused("TW_SPIN_NS", "60000000000", "a decimal count in 0..100000000");
  expect_refused("TW_SPIN_NS", "12us", "a decimal count");
  expect_refused("TW_SPIN_NS", "99999999999999999999999", "a decimal count");
  expect_refused("TW_PACKET_BYTES", "63", "in 64..");
  expect_refused("TW_BOOTSTRAP_TIMEOUT_MS", "0", "in 1..");
  ScopedEnv e("TW_SPIN_NS", "0");
  EXPECT_EQ(knob_count("TW_SPIN_NS"), 0U);
}

TEST(Knobs, UnsetOrEmptyMeansTheDefault) {
  ::unsetenv("TW_YIELD_NS");
  EXPECT_FALSE(knob_count("TW_YIELD_NS").has_value());
  EXPECT_EQ(knob_count_or("TW_YIELD_NS", 77), 77U);
  ScopedEnv e("TW_YIELD_NS", "");
  EXPECT_EQ(knob_count_or("TW_YIELD_NS", 77), 77U);
}

TEST(Knobs, ByteCountsTakeBinarySuffixes) {
  {
    ScopedEnv e("TW_PACKET_BYTES", "16k");
    EXPECT_EQ(knob_count("TW_PACKET_BYTES"), 16384U);
  }
  {
    ScopedEnv e("TW_SHM_ARENA_BYTES", "2G");
    EXPECT_EQ(knob_count("TW_SHM_ARENA_BYTES"), 2ULL << 30);
  }
  expect_refused("TW_PACKET_BYTES", "16kb", "a byte count");
  expect_refused("TW_PACKET_BYTES", "1g", "in 64..");  // above the 64 MiB range
  expect_refused("TW_SHM_ARENA_BYTES", "99999999999g", "a byte count");
  // Only byte knobs take a suffix.
  expect_refused("TW_SPIN_NS", "1k", "a decimal count");
}

TEST(Knobs, ChoicesAndNumbers) {
  {
    ScopedEnv e("TW_KERNEL_LEVEL", "avx9");
    EXPECT_THROW((void)knob_text("TW_KERNEL_LEVEL"), Error);
  }
  {
    ScopedEnv e("TW_KERNEL_LEVEL", "scalar");
    EXPECT_EQ(knob_text("TW_KERNEL_LEVEL"), "scalar");
  }
  // A real-valued knob of a program's own table, read by the same parser.
  constexpr Knob kScale{
      "TW_TEST_CORE_SCALE", KnobKind::real, 0, 1000, kNoDefault, {}, "1", "tests", "a scale"};
  {
    ScopedEnv e("TW_TEST_CORE_SCALE", "0.01");
    EXPECT_DOUBLE_EQ(*read_real(kScale), 0.01);
  }
  {
    ScopedEnv e("TW_TEST_CORE_SCALE", "1001");
    EXPECT_THROW((void)read_real(kScale), Error);
  }
  ScopedEnv e("TW_TEST_CORE_SCALE", "lots");
  EXPECT_THROW((void)read_real(kScale), Error);
  EXPECT_THROW((void)read_count(kScale), Error);  // a number read as a count
}

// Each default is stated once, in the table: the readers' constants are the
// table's (knob_default), and the text tw-info and the README show is made
// from the same number.
TEST(Knobs, DefaultsAreTheTables) {
  EXPECT_EQ(knob_default("TW_PACKET_BYTES"), 65536U);
  EXPECT_EQ(default_text(knob("TW_PACKET_BYTES")), "64 KiB");
  EXPECT_EQ(default_text(knob("TW_SHM_ARENA_BYTES")), "8 GiB");
  EXPECT_EQ(default_text(knob("TW_SPIN_NS")),
            "20000, or 0 when the host's ranks outnumber its CPUs");
  EXPECT_EQ(default_text(knob("TW_TRANSPORT")), "auto");
  for (const Knob& k : knobs()) {
    if (k.value == kNoDefault) continue;
    EXPECT_GE(k.value, k.min) << k.name;
    EXPECT_LE(k.value, k.max) << k.name;
  }
}

TEST(Knobs, TheTableIsCompleteAndEachEntryIsDocumented) {
  for (const Knob& k : knobs()) {
    EXPECT_TRUE(k.name.starts_with("TW_")) << k.name;
    EXPECT_FALSE(k.help.empty()) << k.name;
    EXPECT_TRUE(k.value != kNoDefault || !k.fallback.empty()) << k.name << " states no default";
    EXPECT_EQ(&knob(k.name), &k);
    if (k.kind == KnobKind::count || k.kind == KnobKind::bytes) {
      EXPECT_LE(k.min, k.max) << k.name;
    }
  }
  EXPECT_THROW((void)knob("TW_NO_SUCH_KNOB"), Error);
  EXPECT_THROW((void)knob_text("TW_SPIN_NS"), Error);  // a count read as text
}

TEST(Knobs, StatesSayWhereEachValueCameFrom) {
  ScopedEnv a("TW_YIELD_NS", "5");
  ScopedEnv b("TW_SPIN_NS", "-5");
  ScopedEnv c("TW_SPINNS", "3");
  ::unsetenv("TW_PACKET_BYTES");
  int seen = 0;
  for (const KnobState& s : knob_states()) {
    if (s.knob->name == "TW_YIELD_NS") {
      EXPECT_EQ(s.value, "5");
      EXPECT_EQ(s.source, "environment");
      ++seen;
    } else if (s.knob->name == "TW_SPIN_NS") {
      EXPECT_EQ(s.value, "-5");
      EXPECT_TRUE(s.source.starts_with("INVALID: expected a decimal count")) << s.source;
      ++seen;
    } else if (s.knob->name == "TW_PACKET_BYTES") {
      EXPECT_EQ(s.value, "64 KiB");
      EXPECT_EQ(s.source, "default");
      ++seen;
    }
  }
  EXPECT_EQ(seen, 3);
  const auto unknown = unknown_knobs();
  EXPECT_NE(std::find(unknown.begin(), unknown.end(), "TW_SPINNS"), unknown.end());
  EXPECT_EQ(std::find(unknown.begin(), unknown.end(), "TW_SPIN_NS"), unknown.end());
  // What every program says of it once (warn_unknown_knobs_once), with the
  // nearest name where one is two edits away at most.
  EXPECT_NE(unknown_knob_warning("TW_SPINNS").find("did you mean TW_SPIN_NS?"), std::string::npos);
  EXPECT_NE(unknown_knob_warning("TW_NOTHING_LIKE_IT").find("tw-info lists them"),
            std::string::npos);
}

// The readers use the table: a bad TW_SPIN_NS fails the completion queue's
// construction instead of running with the default.
TEST(Knobs, ABadSpinTimeFailsTheCompletionQueue) {
  auto dev = verbs::Device::open("shm");
  ScopedEnv e("TW_SPIN_NS", "-5");
  try {
    (void)dev->create_completion_queue(16);
    FAIL() << "TW_SPIN_NS=-5 was accepted";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("TW_SPIN_NS='-5'"), std::string::npos) << err.what();
  }
}

TEST(Clock, DeadlinesExpireAndRoundUpForPoll) {
  EXPECT_TRUE(Deadline::at(now_ns() - 1).expired());
  EXPECT_FALSE(Deadline::never().expired());
  EXPECT_EQ(Deadline::never().poll_timeout_ms(), -1);
  EXPECT_EQ(Deadline::at(now_ns() - 1).poll_timeout_ms(), 0);
  const int ms = Deadline::after(std::chrono::microseconds(1500)).poll_timeout_ms();
  EXPECT_GE(ms, 1);
  EXPECT_LE(ms, 2);
}

// A file written whole, or not at all: the full disk is a file-size limit
// (RLIMIT_FSIZE: writes past it fail with EFBIG, as ENOSPC would on a full
// filesystem), and neither the file nor its partial copy may be left.
TEST(AtomicFile, WholeOrNotAtAllAndTheErrorNamesThePath) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("tw-atomic-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "frame.bin").string();
  const std::string bytes(256 * 1024, 'x');
  {
    AtomicFile f(path);
    ASSERT_EQ(std::fwrite(bytes.data(), 1, bytes.size(), f.get()), bytes.size());
    f.commit();
  }
  EXPECT_EQ(fs::file_size(path), bytes.size());
  fs::remove(path);

  rlimit old{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &old), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = old;
  small.rlim_cur = 4096;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string error;
  try {
    AtomicFile f(path);
    (void)std::fwrite(bytes.data(), 1, bytes.size(), f.get());
    f.commit();
  } catch (const Error& e) {
    error = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_NE(error.find("writing " + path), std::string::npos) << error;
  EXPECT_NE(error.find(std::strerror(EFBIG)), std::string::npos) << error;
  EXPECT_TRUE(fs::is_empty(dir)) << "a partial or truncated file was left in " << dir;
  // A place that cannot be written is named too.
  EXPECT_THROW(
      {
        try {
          AtomicFile f("/nonexistent-dir/frame.png");
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("cannot create /nonexistent-dir/frame.png"),
                    std::string::npos);
          throw;
        }
      },
      Error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tw::core
