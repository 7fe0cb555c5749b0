// tw-demo's live view on tilewire::relay (see live_view.hpp).
#include "live_view.hpp"

#include <fmt/core.h>

#include <cstdio>
#include <cstring>
#include <span>

#include "tilewire/relay/relay_sink.hpp"
#include "tilewire/relay/server.hpp"

namespace tw::demo {

namespace {
// Where the display ranks' relay sinks send their frames (rank 0's relay).
struct RelayAddress {
  std::uint16_t port = 0;
  char token[40] = {};
};
}  // namespace

struct LiveView::State {
  std::unique_ptr<relay::Server> server;
  std::unique_ptr<relay::RelaySink> sink;
};

LiveView::LiveView(const LiveViewOptions& options, verbs::Bootstrap& boot,
                   pipeline::Pipeline& pipeline, const pipeline::PipelineConfig& config, bool shows)
    : state_(std::make_unique<State>()) {
  RelayAddress addr;
  relay::ServerOptions so;
  so.listen_on(options.serve);  // every rank: a bad one fails everywhere, not only on rank 0
  if (boot.rank() == 0) {
    state_->server = std::make_unique<relay::Server>(so);
    addr.port = state_->server->port();
    std::snprintf(addr.token, sizeof(addr.token), "%s", state_->server->token().c_str());
    fmt::print("tw-demo: watch and steer at {}\n", state_->server->url());
    std::fflush(stdout);
  }
  const auto all = boot.allgather(std::as_bytes(std::span(&addr, 1)));
  std::memcpy(&addr, all[0].data(), sizeof(addr));
  if (!shows) return;
  relay::RelaySinkOptions ro;
  ro.encode = {relay::parse_codec(options.codec), options.quality};
  ro.budget_bytes_per_second = options.budget_mbps * 1e6;
  ro.vds_width = config.vds_width;
  ro.vds_height = config.vds_height;
  for (const auto& d : config.displays)
    ro.displays.push_back(d.rect);
  std::vector<std::string> feeds = options.relay_to;
  // The other display ranks reach rank 0's relay where it listens (a wall
  // across hosts needs --serve on an address they can reach).
  if (boot.rank() != 0)
    feeds.push_back("ws://" + (so.address == "0.0.0.0" ? "127.0.0.1" : so.address) + ":" +
                    std::to_string(addr.port) + "/feed?token=" + addr.token);
  state_->sink = std::make_unique<relay::RelaySink>(ro, state_->server.get(), feeds);
  pipeline.add_sink(*state_->sink);
}

LiveView::~LiveView() = default;

Steering LiveView::steering() const {
  if (!state_->server) return {};
  const relay::View v = state_->server->view();
  return {v.azimuth, v.elevation, v.seq};
}

void LiveView::annotate(double render_ms, double azimuth, double elevation) {
  if (!state_->sink) return;
  state_->sink->annotate("render_ms", render_ms);
  state_->sink->annotate("azimuth", azimuth);
  state_->sink->annotate("elevation", elevation);
}

bool LiveView::finish(std::uint64_t steered) {
  // Read before the sink goes: a relay that was never reached (a wrong
  // --relay-to) is an error of the run, not a silence.
  const std::vector<std::string> unreached =
      state_->sink ? state_->sink->unreached_feeds() : std::vector<std::string>{};
  for (const std::string& u : unreached)
    std::fprintf(stderr, "tw-demo: no frame reached the relay at %s\n", u.c_str());
  state_->sink.reset();  // its last frame is published now
  if (!state_->server) return unreached.empty();
  const relay::ServerCounters c = state_->server->counters();
  fmt::print(
      "tw-demo: relay: {} frames published, {} sent to viewers, {} dropped for slow viewers, "
      "{} steering requests\n",
      c.published, c.sent, c.dropped, steered);
  return unreached.empty();
}

}  // namespace tw::demo
