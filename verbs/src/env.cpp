// env_count: strict reading of TW_* counts.
#include "tilewire/verbs/env.hpp"

#include <cstdlib>
#include <string>

#include "tilewire/verbs/error.hpp"

namespace tw::verbs {

std::uint64_t env_count(const char* name, std::uint64_t fallback, std::uint64_t lo,
                        std::uint64_t hi) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 10);
  if (end == v || *end != '\0' || *v == '-' || n < lo || n > hi)
    throw Error(std::string(name) + "=" + v + ": expected a count in " + std::to_string(lo) +
                ".." + std::to_string(hi));
  return n;
}

}  // namespace tw::verbs
