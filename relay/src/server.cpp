// The relay server (server.hpp): Boost.Beast on one io_context thread. Every
// session object lives only while one of its asynchronous operations is
// pending, so a viewer that goes away takes nothing else with it.
#include "tilewire/relay/server.hpp"

#include <sys/random.h>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "page.hpp"
#include "tilewire/core/error.hpp"

namespace tw::relay {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

class ViewerSession;
class FeedSession;

std::string random_token() {
  unsigned char bytes[16];
  std::size_t got = 0;
  while (got < sizeof(bytes)) {
    const ssize_t n = ::getrandom(bytes + got, sizeof(bytes) - got, 0);
    if (n < 0) throw_errno("getrandom", errno, "(relay token)");
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string t;
  for (const unsigned char b : bytes) {
    t += kHex[b >> 4U];
    t += kHex[b & 15U];
  }
  return t;
}

// The value of `key` in a query string ("a=1&token=..."), or empty.
std::string_view query_value(std::string_view query, std::string_view key) {
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view part = query.substr(0, amp);
    if (part.size() > key.size() && part.substr(0, key.size()) == key && part[key.size()] == '=')
      return part.substr(key.size() + 1);
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return {};
}

// Compares in time independent of where they differ.
bool same_token(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

struct Server::Impl {
  ServerOptions opt;
  std::string token;
  std::uint16_t port = 0;
  // Touched on the server's thread only.
  std::set<ViewerSession*> viewers;
  std::set<FeedSession*> feeds;
  std::map<std::int32_t, std::shared_ptr<const RelayFrame>> latest;  // by display
  // Any thread.
  std::atomic<std::uint64_t> published{0}, sent{0}, dropped{0}, bytes_sent{0}, refused{0};
  std::atomic<int> n_viewers{0}, n_feeds{0};
  mutable std::mutex mu;
  mutable std::condition_variable view_changed;
  View view;
  std::mutex publish_mu;
  std::function<void(const std::shared_ptr<const RelayFrame>&)> on_publish;
  // Declared last: destroyed first, with the sessions its handlers hold.
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::thread thread;

  void accept();
  void deliver(const std::shared_ptr<const RelayFrame>& f);  // server's thread
  void publish(std::shared_ptr<const RelayFrame> f);
  void steer(std::string_view text);
};

namespace {

class ViewerSession : public std::enable_shared_from_this<ViewerSession> {
 public:
  ViewerSession(Server::Impl& s, tcp::socket socket) : s_(s), ws_(std::move(socket)) {}
  ~ViewerSession() {
    if (s_.viewers.erase(this) != 0) --s_.n_viewers;
  }

  void start(const http::request<http::empty_body>& req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(4096);  // steering requests only
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (!ec) self->opened();
    });
  }

  // The newest frame of its display replaces one not yet sent.
  void offer(const std::shared_ptr<const RelayFrame>& f) {
    auto& slot = pending_[f->display];
    if (slot) ++dropped_, ++s_.dropped;
    slot = f;
    if (!writing_) write_next();
  }

 private:
  void opened() {
    // A bounded kernel queue per viewer: a viewer that stops reading holds
    // at most this much, then its frames wait here (and are replaced).
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().set_option(net::socket_base::send_buffer_size(256 << 10),
                                                     ignored);
    s_.viewers.insert(this);
    ++s_.n_viewers;
    for (const auto& [display, f] : s_.latest)
      offer(f);
    read();
  }

  void read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      if (self->ws_.got_text()) self->s_.steer(beast::buffers_to_string(self->in_.data()));
      self->in_.consume(self->in_.size());
      self->read();
    });
  }

  void write_next() {
    if (pending_.empty()) {
      writing_ = false;
      return;
    }
    writing_ = true;
    // Displays in turn: a wall's last display is never starved by a first
    // one that always has a newer frame by the time a write ends.
    auto next = pending_.upper_bound(last_display_);
    if (next == pending_.end()) next = pending_.begin();
    last_display_ = next->first;
    current_ = std::move(next->second);
    pending_.erase(next);
    text_ = R"({"type":"frame","meta":)" + current_->meta + R"(,"viewer":{"sent":)" +
            std::to_string(sent_) + R"(,"dropped":)" + std::to_string(dropped_) + R"(,"bytes":)" +
            std::to_string(bytes_) + R"(,"viewers":)" + std::to_string(s_.n_viewers.load()) + "}}";
    ws_.text(true);
    ws_.async_write(net::buffer(text_),
                    [self = shared_from_this()](beast::error_code ec, std::size_t) {
                      if (ec) return self->close();
                      self->ws_.binary(true);
                      self->ws_.async_write(net::buffer(self->current_->image),
                                            [self](beast::error_code ec2, std::size_t n) {
                                              if (ec2) return self->close();
                                              ++self->sent_, ++self->s_.sent;
                                              self->bytes_ += n;
                                              self->s_.bytes_sent += n;
                                              self->write_next();
                                            });
                    });
  }

  void close() {
    if (s_.viewers.erase(this) != 0) --s_.n_viewers;
    pending_.clear();
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().close(ignored);
  }

  Server::Impl& s_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer in_;
  std::map<std::int32_t, std::shared_ptr<const RelayFrame>> pending_;
  std::shared_ptr<const RelayFrame> current_;
  std::string text_;
  bool writing_ = false;
  std::int32_t last_display_ = -1;
  std::uint64_t sent_ = 0, dropped_ = 0, bytes_ = 0;
};

// Frames in from a display sink of another process, or another relay: a
// JSON text message (its meta), then the image as a binary one.
class FeedSession : public std::enable_shared_from_this<FeedSession> {
 public:
  FeedSession(Server::Impl& s, tcp::socket socket) : s_(s), ws_(std::move(socket)) {}
  ~FeedSession() {
    if (s_.feeds.erase(this) != 0) --s_.n_feeds;
  }
  void start(const http::request<http::empty_body>& req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(s_.opt.max_frame_bytes + 65536);
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec) return;
      self->s_.feeds.insert(self.get());
      ++self->s_.n_feeds;
      self->read();
    });
  }

 private:
  void read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (!self->take()) {
        ++self->s_.refused;
        beast::error_code ignored;
        self->ws_.next_layer().socket().close(ignored);
        return;
      }
      self->in_.consume(self->in_.size());
      self->read();
    });
  }

  // false: not the protocol; the feed is closed.
  bool take() {
    if (ws_.got_text()) {
      const auto meta = nlohmann::json::parse(beast::buffers_to_string(in_.data()), nullptr, false);
      if (!meta.is_object() || !meta.contains("frame") || !meta.contains("display") ||
          !meta["frame"].is_number_unsigned() || !meta["display"].is_number_integer())
        return false;
      const auto display = meta["display"].get<std::int64_t>();
      if (display < 0 || display >= 4096) return false;
      next_ = std::make_shared<RelayFrame>();
      next_->frame = meta["frame"].get<std::uint32_t>();
      next_->display = static_cast<std::int32_t>(display);
      next_->meta = meta.dump();
      return true;
    }
    if (!next_) return false;  // an image without its meta
    next_->image.resize(in_.size());
    net::buffer_copy(net::buffer(next_->image), in_.data());
    s_.publish(std::move(next_));
    next_.reset();
    return true;
  }

  Server::Impl& s_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer in_;
  std::shared_ptr<RelayFrame> next_;
};

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(Server::Impl& s, tcp::socket socket) : s_(s), stream_(std::move(socket)) {}

  void start() {
    parser_.emplace();
    parser_->header_limit(8192);
    parser_->body_limit(0);  // GET only
    stream_.expires_after(std::chrono::seconds(10));
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

 private:
  void on_read(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
        ec == net::error::connection_reset || ec == net::error::eof)
      return;  // gone, or said nothing in time
    if (ec) return respond(http::status::bad_request, "malformed request: " + ec.message());
    const auto& req = parser_->get();
    const std::string_view target(req.target().data(), req.target().size());
    const std::size_t q = target.find('?');
    const std::string_view path = target.substr(0, q);
    const std::string_view query = q == std::string_view::npos ? "" : target.substr(q + 1);
    if (req.method() != http::verb::get)
      return respond(http::status::method_not_allowed, "only GET is served");
    const bool page = path == "/" || path == "/index.html";
    const bool socket = path == "/ws" || path == "/feed";
    if (!page && !socket && path != "/stats")
      return respond(http::status::not_found,
                     "no such page (the relay serves /, /ws, /feed, /stats)");
    if (!same_token(query_value(query, "token"), s_.token))
      return respond(http::status::forbidden,
                     "a valid access token is needed: ?token=... as tw-relay printed it");
    if (page)
      return respond(http::status::ok, std::string(kViewerPage), "text/html; charset=utf-8");
    if (path == "/stats") return respond(http::status::ok, stats(), "application/json");
    if (!websocket::is_upgrade(req))
      return respond(http::status::bad_request, std::string(path) + " expects a WebSocket upgrade");
    if (path == "/ws") {
      if (s_.n_viewers.load() >= s_.opt.max_viewers)
        return respond(http::status::service_unavailable, "too many viewers");
      std::make_shared<ViewerSession>(s_, stream_.release_socket())->start(parser_->release());
      return;
    }
    std::make_shared<FeedSession>(s_, stream_.release_socket())->start(parser_->release());
  }

  std::string stats() const {
    nlohmann::json j;
    j["viewers"] = s_.n_viewers.load();
    j["feeds"] = s_.n_feeds.load();
    j["published"] = s_.published.load();
    j["sent"] = s_.sent.load();
    j["dropped"] = s_.dropped.load();
    j["bytes_sent"] = s_.bytes_sent.load();
    j["refused"] = s_.refused.load();
    return j.dump();
  }

  void respond(http::status status, std::string body, const char* type = "text/plain") {
    if (status != http::status::ok) ++s_.refused;
    res_.result(status);
    res_.version(11);
    res_.set(http::field::server, "tw-relay");
    res_.set(http::field::content_type, type);
    res_.set(http::field::cache_control, "no-store");
    res_.keep_alive(false);
    res_.body() = status == http::status::ok ? std::move(body) : "tw-relay: " + body + "\n";
    res_.prepare_payload();
    http::async_write(stream_, res_, [self = shared_from_this()](beast::error_code, std::size_t) {
      beast::error_code ignored;
      self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    });
  }

  Server::Impl& s_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::empty_body>> parser_;
  http::response<http::string_body> res_;
};

}  // namespace

void Server::Impl::accept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted) return;  // stopping
    if (!ec) std::make_shared<HttpSession>(*this, std::move(socket))->start();
    accept();
  });
}

void Server::Impl::deliver(const std::shared_ptr<const RelayFrame>& f) {
  latest[f->display] = f;
  for (ViewerSession* v : viewers)
    v->offer(f);
}

void Server::Impl::publish(std::shared_ptr<const RelayFrame> f) {
  ++published;
  {
    const std::lock_guard<std::mutex> lock(publish_mu);
    if (on_publish) on_publish(f);
  }
  net::post(ioc, [this, f = std::move(f)] { deliver(f); });
}

void Server::Impl::steer(std::string_view text) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object() || j.value("type", std::string()) != "view") return;
  const auto az = j.find("azimuth"), el = j.find("elevation");
  if (az == j.end() || el == j.end() || !az->is_number() || !el->is_number()) return;
  const double a = az->get<double>(), e = el->get<double>();
  if (!std::isfinite(a) || !std::isfinite(e)) return;
  {
    const std::lock_guard<std::mutex> lock(mu);
    view.azimuth = std::fmod(a, 360.0);
    view.elevation = std::clamp(e, -89.0, 89.0);
    ++view.seq;
  }
  view_changed.notify_all();
}

void ServerOptions::listen_on(const std::string& address_port) {
  const std::size_t colon = address_port.rfind(':');
  const std::string port_text = colon == std::string::npos ? "" : address_port.substr(colon + 1);
  char* end = nullptr;
  const long p = port_text.empty() ? -1 : std::strtol(port_text.c_str(), &end, 10);
  if (colon == 0 || colon == std::string::npos || p < 0 || *end != '\0' || p > 65535)
    throw Error("relay: listen address '" + address_port +
                "': expected ADDRESS:PORT, port 0-65535");
  address = address_port.substr(0, colon);
  port = static_cast<std::uint16_t>(p);
}

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.opt = std::move(options);
  s.token = s.opt.token.empty() ? random_token() : s.opt.token;
  const std::string where = s.opt.address + ":" + std::to_string(s.opt.port);
  beast::error_code ec;
  const auto addr = net::ip::make_address(s.opt.address, ec);
  if (ec) throw Error("relay: listen address '" + s.opt.address + "': " + ec.message());
  const tcp::endpoint ep(addr, s.opt.port);
  if (s.acceptor.open(ep.protocol(), ec); !ec)
    if (s.acceptor.set_option(net::socket_base::reuse_address(true), ec); !ec)
      if (s.acceptor.bind(ep, ec); !ec)
        s.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw Error("relay: cannot listen on " + where + ": " + ec.message());
  s.port = s.acceptor.local_endpoint().port();
  s.accept();
  s.thread = std::thread([&s] { s.ioc.run(); });
}

Server::~Server() {
  impl_->ioc.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint16_t Server::port() const noexcept {
  return impl_->port;
}
const std::string& Server::token() const noexcept {
  return impl_->token;
}
const std::string& Server::address() const noexcept {
  return impl_->opt.address;
}
std::string Server::url() const {
  return "http://" + impl_->opt.address + ":" + std::to_string(impl_->port) +
         "/?token=" + impl_->token;
}

void Server::publish(std::shared_ptr<const RelayFrame> frame) {
  impl_->publish(std::move(frame));
}

void Server::on_publish(std::function<void(const std::shared_ptr<const RelayFrame>&)> f) {
  const std::lock_guard<std::mutex> lock(impl_->publish_mu);
  impl_->on_publish = std::move(f);
}

View Server::view() const {
  const std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->view;
}

bool Server::wait_view(std::uint64_t seq, Deadline d, View& out) const {
  std::unique_lock<std::mutex> lock(impl_->mu);
  const std::int64_t left = d.at_ns() == INT64_MAX ? INT64_MAX / 2 : d.at_ns() - now_ns();
  const bool got =
      impl_->view_changed.wait_for(lock, std::chrono::nanoseconds(std::max<std::int64_t>(left, 0)),
                                   [&] { return impl_->view.seq > seq; });
  out = impl_->view;
  return got;
}

ServerCounters Server::counters() const {
  const Impl& s = *impl_;
  return {s.n_viewers.load(), s.n_feeds.load(),    s.published.load(), s.sent.load(),
          s.dropped.load(),   s.bytes_sent.load(), s.refused.load()};
}

}  // namespace tw::relay
