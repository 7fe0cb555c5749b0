// Feed (relay_sink.hpp): frames pushed to another relay's /feed WebSocket.
// A private io_context runs each step with a deadline on the stream, so a
// relay that stops reading costs this thread at most its timeout.
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include "tilewire/core/error.hpp"
#include "tilewire/relay/relay_sink.hpp"
#include "tilewire/relay/upstream.hpp"

namespace tw::relay {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

struct Feed::Impl {
  std::string url, host, port, target;
  std::mutex mu;
  std::condition_variable wake;
  std::shared_ptr<const RelayFrame> next;
  bool stop = false;
  std::atomic<std::uint64_t> sent{0}, dropped{0};
  std::string error;
  std::thread thread;
  void run();
  void fail(const std::string& what) {
    const std::lock_guard<std::mutex> lock(mu);
    error = what;
  }
};

Feed::Feed(std::string url) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.url = std::move(url);
  const WsUrl u = parse_ws_url(s.url, "/feed");
  s.host = u.host;
  s.port = u.port;
  s.target = u.target;
  s.thread = std::thread([&s] { s.run(); });
}

Feed::~Feed() {
  {
    const std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->stop = true;
  }
  impl_->wake.notify_all();
  impl_->thread.join();
}

void Feed::offer(std::shared_ptr<const RelayFrame> f) {
  {
    const std::lock_guard<std::mutex> lock(impl_->mu);
    if (impl_->next) ++impl_->dropped;
    impl_->next = std::move(f);
  }
  impl_->wake.notify_one();
}

std::uint64_t Feed::sent() const noexcept {
  return impl_->sent.load();
}
std::uint64_t Feed::dropped() const noexcept {
  return impl_->dropped.load();
}
const std::string& Feed::url() const noexcept {
  return impl_->url;
}

std::string Feed::last_error() const {
  const std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->error;
}

void Feed::Impl::run() {
  net::io_context ioc;
  std::optional<websocket::stream<beast::tcp_stream>> ws;
  std::int64_t retry_at = 0;
  constexpr auto kStep = std::chrono::seconds(5);
  // Runs the pending operation to its end; false: it failed (or timed out).
  const auto finish = [&](beast::error_code& ec) {
    ioc.restart();
    ioc.run();
    return !ec;
  };
  for (;;) {
    std::shared_ptr<const RelayFrame> f;
    {
      std::unique_lock<std::mutex> lock(mu);
      wake.wait(lock, [&] { return next != nullptr || stop; });
      if (stop) return;
      f = std::move(next);
      next.reset();
    }
    if (!ws) {
      if (now_ns() < retry_at) {
        ++dropped;
        continue;
      }
      retry_at = now_ns() + 1'000'000'000;
      ws.emplace(ioc);
      beast::error_code ec;
      tcp::resolver resolver(ioc);
      const auto found = resolver.resolve(host, port, ec);
      if (ec) {
        fail("cannot resolve " + host + ": " + ec.message());
        ws.reset();
        ++dropped;
        continue;
      }
      beast::get_lowest_layer(*ws).expires_after(kStep);
      beast::get_lowest_layer(*ws).async_connect(
          found, [&](beast::error_code e, const tcp::endpoint&) { ec = e; });
      if (finish(ec)) {
        beast::get_lowest_layer(*ws).expires_after(kStep);
        ws->async_handshake(host + ":" + port, target, [&](beast::error_code e) { ec = e; });
        finish(ec);
      }
      if (ec) {
        fail("cannot join " + url + ": " + ec.message());
        ws.reset();
        ++dropped;
        continue;
      }
    }
    beast::error_code ec;
    beast::get_lowest_layer(*ws).expires_after(kStep);
    ws->text(true);
    ws->async_write(net::buffer(f->meta), [&](beast::error_code e, std::size_t) { ec = e; });
    if (finish(ec)) {
      beast::get_lowest_layer(*ws).expires_after(kStep);
      ws->binary(true);
      ws->async_write(net::buffer(f->image), [&](beast::error_code e, std::size_t) { ec = e; });
      finish(ec);
    }
    if (ec) {
      fail("lost " + url + ": " + ec.message());
      ws.reset();
      ++dropped;
      continue;
    }
    ++sent;
  }
}

}  // namespace tw::relay
