// tw-relay: an image relay on its own, for a remote site or a second view of
// a running composite. It serves viewers like the relay inside tw-demo
// --serve, and takes its frames from another relay (--from, as a viewer of
// it) and/or from display sinks and relays that push to its /feed; --to
// pushes everything it gets on to further relays.
//
//   tw-relay --listen 0.0.0.0:8090 --from 'ws://cluster:8080/ws?token=T'
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <csignal>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/relay/relay_sink.hpp"
#include "tilewire/relay/server.hpp"
#include "tilewire/relay/upstream.hpp"

int main(int argc, char** argv) {
  CLI::App app{"tw-relay: serve a tilewire composite to browsers, relayed from elsewhere"};
  std::string listen = "127.0.0.1:8090", token;
  std::vector<std::string> from, to;
  double seconds = 0;
  app.add_option("--listen", listen, "ADDRESS:PORT to serve on (port 0: any)")
      ->capture_default_str();
  app.add_option("--token", token, "access token (default: random, printed)");
  app.add_option("--from", from, "take frames from this relay: ws://host:port/ws?token=T");
  app.add_option("--to", to, "push every frame on to this relay: ws://host:port/feed?token=T");
  app.add_option("--seconds", seconds, "stop after this long (0: when interrupted)")
      ->check(tw::support::cli::RealRange(0, 1e7));
  tw::support::cli::harden(app, "tw-relay");
  CLI11_PARSE(app, argc, argv);
  try {
    tw::relay::ServerOptions so;
    so.listen_on(listen);
    so.token = token;
    tw::relay::Server server(so);
    std::vector<std::unique_ptr<tw::relay::Feed>> feeds;
    for (const std::string& url : to)
      feeds.push_back(std::make_unique<tw::relay::Feed>(url));
    if (!feeds.empty())
      server.on_publish([&feeds](const std::shared_ptr<const tw::relay::RelayFrame>& f) {
        for (const auto& feed : feeds)
          feed->offer(f);
      });
    std::vector<std::unique_ptr<tw::relay::Upstream>> ups;
    for (const std::string& url : from)
      ups.push_back(std::make_unique<tw::relay::Upstream>(url, server));
    fmt::print("tw-relay: serving at {}\n", server.url());
    fmt::print("tw-relay: feed it at ws://{}:{}/feed?token={}\n", server.address(), server.port(),
               server.token());
    std::fflush(stdout);

    // Wait for SIGINT or SIGTERM (or the time given), then say what went through.
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    if (seconds > 0) {
      const timespec ts{
          static_cast<time_t>(seconds),
          static_cast<long>((seconds - static_cast<double>(static_cast<time_t>(seconds))) * 1e9)};
      (void)sigtimedwait(&set, nullptr, &ts);
    } else {
      int sig = 0;
      (void)sigwait(&set, &sig);
    }
    const tw::relay::ServerCounters c = server.counters();
    std::uint64_t pulled = 0;
    for (const auto& u : ups)
      pulled += u->received();
    fmt::print(
        "tw-relay: {} frames in ({} from upstream relays), {} sent to viewers, {} dropped for slow "
        "viewers, {} requests refused\n",
        c.published, pulled, c.sent, c.dropped, c.refused);
    for (const auto& u : ups)
      if (!u->last_error().empty()) fmt::print("tw-relay: upstream: {}\n", u->last_error());
    for (const auto& f : feeds)
      if (!f->last_error().empty()) fmt::print("tw-relay: downstream: {}\n", f->last_error());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tw-relay: %s\n", e.what());
    return 1;
  }
  return 0;
}
