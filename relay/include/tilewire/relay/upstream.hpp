// Upstream: a relay at a remote site takes its frames from another relay by
// connecting to that relay's /ws as one more viewer (an outgoing connection:
// what a site's firewall allows) and publishing what arrives into its own
// Server. Like every viewer it gets the newest frame of each display and
// never slows the relay it reads from; it reconnects (at most once a second)
// when that relay goes away.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "tilewire/relay/server.hpp"

namespace tw::relay {

class Upstream {
 public:
  // `url`: ws://host:port/ws?token=T (throws tw::Error naming a malformed
  // one). `into` outlives the Upstream.
  Upstream(std::string url, Server& into);
  ~Upstream();
  Upstream(const Upstream&) = delete;
  Upstream& operator=(const Upstream&) = delete;

  std::uint64_t received() const noexcept;
  std::string last_error() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// "ws://host:port/target" into its parts (throws tw::Error naming the URL
// and what is wrong); `default_target` when the URL has no path.
struct WsUrl {
  std::string host, port, target;
};
WsUrl parse_ws_url(const std::string& url, const std::string& default_target);

}  // namespace tw::relay
