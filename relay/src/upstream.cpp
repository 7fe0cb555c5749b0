// Upstream (upstream.hpp): one viewer connection to another relay, on a
// thread with its own io_context; and the ws:// URLs Feed and Upstream take.
#include "tilewire/relay/upstream.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include "tilewire/core/error.hpp"

namespace tw::relay {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

WsUrl parse_ws_url(const std::string& url, const std::string& default_target) {
  constexpr std::string_view kScheme = "ws://";
  if (url.rfind(kScheme, 0) != 0)
    throw Error("relay URL '" + url + "': expected ws://host:port" + default_target + "?token=...");
  const std::string rest = url.substr(kScheme.size());
  const std::size_t slash = rest.find('/');
  const std::string hostport = rest.substr(0, slash);
  WsUrl u;
  u.target = slash == std::string::npos ? default_target : rest.substr(slash);
  const std::size_t colon = hostport.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == hostport.size())
    throw Error("relay URL '" + url + "': expected host:port after ws://");
  u.host = hostport.substr(0, colon);
  u.port = hostport.substr(colon + 1);
  return u;
}

struct Upstream::Impl {
  std::string url;
  WsUrl where;
  Server& into;
  std::atomic<std::uint64_t> received{0};
  mutable std::mutex mu;
  std::condition_variable wake;
  bool stop = false;
  std::string error;
  net::io_context ioc;
  std::optional<websocket::stream<beast::tcp_stream>> ws;
  beast::flat_buffer in;
  std::shared_ptr<RelayFrame> next;
  std::thread thread;

  Impl(std::string u, Server& s) : url(std::move(u)), where(parse_ws_url(url, "/ws")), into(s) {}
  void fail(const std::string& what) {
    const std::lock_guard<std::mutex> lock(mu);
    error = what + " (" + url + ")";
  }
  void read() {
    ws->async_read(in, [this](beast::error_code ec, std::size_t) {
      if (ec) return fail("lost: " + ec.message());
      if (!take()) return fail("not a relay's frame stream");
      in.consume(in.size());
      read();
    });
  }
  bool take() {
    if (ws->got_text()) {
      const auto j = nlohmann::json::parse(beast::buffers_to_string(in.data()), nullptr, false);
      if (!j.is_object() || !j.contains("meta") || !j["meta"].is_object()) return false;
      const auto& m = j["meta"];
      if (!m.contains("frame") || !m["frame"].is_number_unsigned() || !m.contains("display") ||
          !m["display"].is_number_integer())
        return false;
      next = std::make_shared<RelayFrame>();
      next->frame = m["frame"].get<std::uint32_t>();
      next->display = m["display"].get<std::int32_t>();
      next->meta = m.dump();
      return true;
    }
    if (!next) return false;
    next->image.resize(in.size());
    net::buffer_copy(net::buffer(next->image), in.data());
    into.publish(std::move(next));
    next.reset();
    ++received;
    return true;
  }
  void run() {
    for (;;) {
      {
        // Under the lock the destructor stops the io_context with: a stop
        // lands either before this (seen here) or after the restart (run()
        // returns at once).
        const std::lock_guard<std::mutex> lock(mu);
        if (stop) return;
        ioc.restart();
      }
      ws.emplace(ioc);
      tcp::resolver resolver(ioc);
      beast::error_code ec;
      const auto found = resolver.resolve(where.host, where.port, ec);
      if (ec) {
        fail("cannot resolve " + where.host + ": " + ec.message());
      } else {
        beast::get_lowest_layer(*ws).expires_after(std::chrono::seconds(5));
        beast::get_lowest_layer(*ws).async_connect(
            found, [this](beast::error_code e, const tcp::endpoint&) {
              if (e) return fail("cannot connect: " + e.message());
              ws->async_handshake(where.host + ":" + where.port, where.target,
                                  [this](beast::error_code e2) {
                                    if (e2) return fail("cannot join: " + e2.message());
                                    beast::get_lowest_layer(*ws).expires_never();
                                    read();
                                  });
            });
        ioc.run();  // until the connection ends, or the destructor stops it
      }
      ws.reset();
      next.reset();
      std::unique_lock<std::mutex> lock(mu);
      if (wake.wait_for(lock, std::chrono::seconds(1), [&] { return stop; })) return;
    }
  }
};

Upstream::Upstream(std::string url, Server& into)
    : impl_(std::make_unique<Impl>(std::move(url), into)) {
  impl_->thread = std::thread([this] { impl_->run(); });
}

Upstream::~Upstream() {
  {
    const std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->stop = true;
    impl_->ioc.stop();
  }
  impl_->wake.notify_all();
  impl_->thread.join();
}

std::uint64_t Upstream::received() const noexcept {
  return impl_->received.load();
}
std::string Upstream::last_error() const {
  const std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->error;
}

}  // namespace tw::relay
