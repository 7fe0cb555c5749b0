// The candidate search, scalar, and the choice of level.
#include <algorithm>

#include "candidates.hpp"
#include "tilewire/compositor/kernels.hpp"

namespace tw::routing::detail {

namespace {

inline bool touches(const Rect& a, const Rect& b) noexcept {
  return a.x < b.right() && b.x < a.right() && a.y < b.bottom() && b.y < a.bottom() && !a.empty() &&
         !b.empty();
}

// The level TW_KERNEL_LEVEL leaves the router (scalar, or the CPU's best).
bool use_avx2() noexcept {
  static const bool avx2 = compositor::best_kernel_level() != compositor::KernelLevel::scalar;
  return avx2;
}

}  // namespace

bool cpu_has_avx2() noexcept {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") != 0;
}

void find_candidates_from(std::size_t first, const Layout& layout, Order order,
                          const CandidateSearch& search, Candidates& turned, Candidates* plain) {
  const SpanOf span_of(layout);
  const Rect area = pixels_of(layout, search.area);
  for (std::size_t i = first; i < layout.sources.size(); ++i) {
    const Source& s = layout.sources[i];
    if (i == search.skip || !touches(s.rect, area)) continue;
    const Layout::TileSpan o = overlap(span_of(s.rect), search.area);
    if (o.empty()) continue;
    const std::uint64_t k = key_of(s, order);
    if (plain == nullptr || k < search.split)
      turned.add(~k, s.rank, o);
    else
      plain->add(k, s.rank, o);
  }
}

void find_candidates_scalar(const Layout& layout, Order order, const CandidateSearch& search,
                            Candidates& turned, Candidates* plain) {
  turned.start(layout.sources.size());
  if (plain != nullptr) plain->start(layout.sources.size());
  find_candidates_from(0, layout, order, search, turned, plain);
}

void find_candidates(const Layout& layout, Order order, const CandidateSearch& search,
                     Candidates& turned, Candidates* plain) {
  if (use_avx2())
    find_candidates_avx2(layout, order, search, turned, plain);
  else
    find_candidates_scalar(layout, order, search, turned, plain);
}

}  // namespace tw::routing::detail
