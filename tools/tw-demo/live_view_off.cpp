// tw-demo's live view where tilewire was configured without the image relay
// (TW_BUILD_RELAY=OFF, as tools/setup's first form builds it): --serve is
// refused on every rank, before the first frame, saying how to get it.
#include "live_view.hpp"

#include "tilewire/core/error.hpp"

namespace tw::demo {

struct LiveView::State {};

LiveView::LiveView(const LiveViewOptions&, verbs::Bootstrap&, pipeline::Pipeline&,
                   const pipeline::PipelineConfig&, bool) {
  throw Error(
      "--serve needs the image relay, and this tw-demo was built without it "
      "(TW_BUILD_RELAY=OFF): tools/setup --relay builds it");
}

LiveView::~LiveView() = default;
Steering LiveView::steering() const {
  return {};
}
void LiveView::annotate(double, double, double) {}
bool LiveView::finish(std::uint64_t) {
  return true;
}

}  // namespace tw::demo
