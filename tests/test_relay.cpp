// The relay server (tilewire::relay) from a client's side: refusals (token,
// traversal, malformed requests, wrong methods) that leave it serving,
// frames to a viewer, steering back, frames in through a feed from a
// RelaySink, and a viewer that never reads costing the others nothing.
#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <string>

#include "tilewire/core/error.hpp"
#include "tilewire/relay/codec.hpp"
#include "tilewire/relay/relay_sink.hpp"
#include "tilewire/relay/server.hpp"
#include "tilewire/relay/upstream.hpp"

namespace tw::relay {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

// One raw request; the status line's code, or 0 if the server just closed.
int raw_request(std::uint16_t port, const std::string& bytes) {
  net::io_context ioc;
  tcp::socket s(ioc);
  s.connect({net::ip::make_address("127.0.0.1"), port});
  net::write(s, net::buffer(bytes));
  std::string reply;
  beast::error_code ec;
  char buf[512];
  for (;;) {
    const std::size_t n = s.read_some(net::buffer(buf), ec);
    reply.append(buf, n);
    if (ec) break;
  }
  if (reply.rfind("HTTP/1.1 ", 0) != 0) return 0;
  return std::stoi(reply.substr(9, 3));
}

int get(std::uint16_t port, const std::string& target) {
  return raw_request(port, "GET " + target + " HTTP/1.1\r\nHost: localhost\r\n\r\n");
}

struct Viewer {
  net::io_context ioc;
  websocket::stream<tcp::socket> ws{ioc};
  Viewer(std::uint16_t port, const std::string& token) {
    ws.next_layer().connect({net::ip::make_address("127.0.0.1"), port});
    ws.handshake("127.0.0.1", "/ws?token=" + token);
  }
  // The next frame: its JSON, and the image.
  nlohmann::json next(std::string& image) {
    beast::flat_buffer b;
    ws.read(b);
    EXPECT_TRUE(ws.got_text());
    auto j = nlohmann::json::parse(beast::buffers_to_string(b.data()));
    b.consume(b.size());
    ws.read(b);
    EXPECT_FALSE(ws.got_text());
    image = beast::buffers_to_string(b.data());
    return j;
  }
};

std::shared_ptr<RelayFrame> frame(std::uint32_t n, std::int32_t display, std::size_t bytes) {
  auto f = std::make_shared<RelayFrame>();
  f->frame = n;
  f->display = display;
  f->meta = R"({"frame":)" + std::to_string(n) + R"(,"display":)" + std::to_string(display) + "}";
  f->image.assign(bytes, static_cast<std::uint8_t>(n));
  return f;
}

TEST(RelayServer, RefusesWhatItShouldAndKeepsServing) {
  Server server(ServerOptions{});
  const std::uint16_t port = server.port();
  const std::string t = server.token();
  EXPECT_EQ(server.address(), "127.0.0.1");  // safe by default
  EXPECT_EQ(t.size(), 32U);
  EXPECT_EQ(get(port, "/"), 403);
  EXPECT_EQ(get(port, "/?token=" + t + "x"), 403);
  EXPECT_EQ(get(port, "/ws?token=wrong"), 403);
  EXPECT_EQ(get(port, "/../../etc/passwd?token=" + t), 404);
  EXPECT_EQ(get(port, "/%2e%2e/%2e%2e/etc/passwd?token=" + t), 404);
  EXPECT_EQ(get(port, "/index.html/../../../etc/shadow?token=" + t), 404);
  EXPECT_EQ(get(port, "/ws?token=" + t), 400);  // not an upgrade
  EXPECT_EQ(raw_request(port, "POST /?token=" + t + " HTTP/1.1\r\nHost: x\r\n\r\n"), 405);
  EXPECT_EQ(raw_request(port, "THIS IS NOT HTTP\r\n\r\n"), 400);
  EXPECT_EQ(
      raw_request(port, "GET / HTTP/1.1\r\nHost: x\r\n" + std::string(20000, 'a') + ": b\r\n\r\n"),
      400);  // headers beyond the limit
  {
    // A client that disconnects in the middle of its request.
    net::io_context ioc;
    tcp::socket s(ioc);
    s.connect({net::ip::make_address("127.0.0.1"), port});
    net::write(s, net::buffer(std::string("GET /?tok")));
  }
  EXPECT_EQ(get(port, "/?token=" + t), 200);
  EXPECT_EQ(get(port, "/stats?token=" + t), 200);
  EXPECT_GE(server.counters().refused, 10U);
}

TEST(RelayServer, AViewerGetsFramesAndSteers) {
  Server server(ServerOptions{});
  Viewer v(server.port(), server.token());
  // The viewer is registered once the handshake is done server-side: publish
  // until it sees one (a newer frame replaces an older one meanwhile).
  server.publish(frame(1, 0, 1000));
  std::string image;
  const nlohmann::json j = v.next(image);
  EXPECT_EQ(j["type"], "frame");
  EXPECT_EQ(j["meta"]["display"], 0);
  EXPECT_EQ(image.size(), 1000U);
  EXPECT_EQ(static_cast<unsigned char>(image[0]), j["meta"]["frame"].get<unsigned>());
  v.ws.text(true);
  v.ws.write(net::buffer(std::string(R"({"type":"view","azimuth":45.5,"elevation":120})")));
  View view;
  ASSERT_TRUE(server.wait_view(0, Deadline::after(std::chrono::seconds(10)), view));
  EXPECT_DOUBLE_EQ(view.azimuth, 45.5);
  EXPECT_DOUBLE_EQ(view.elevation, 89.0);  // clamped
  // Garbage steering is ignored, not fatal.
  v.ws.write(net::buffer(std::string("{not json")));
  v.ws.write(net::buffer(std::string(R"({"type":"view","azimuth":"x","elevation":1})")));
  v.ws.write(net::buffer(std::string(R"({"type":"view","azimuth":10,"elevation":5})")));
  ASSERT_TRUE(server.wait_view(view.seq, Deadline::after(std::chrono::seconds(10)), view));
  EXPECT_DOUBLE_EQ(view.azimuth, 10);
}

// A viewer that never reads: frames for it are replaced, the publisher
// never waits, and a reading viewer still gets the newest frame.
TEST(RelayServer, AStalledViewerCostsTheOthersNothing) {
  Server server(ServerOptions{});
  Viewer stalled(server.port(), server.token());
  Viewer reader(server.port(), server.token());
  constexpr int kFrames = 400;
  std::string image;
  server.publish(frame(0, 0, 16));
  (void)reader.next(image);  // both are registered by now (in accept order)
  for (std::uint32_t f = 1; f <= kFrames; ++f)
    server.publish(frame(f, 0, 64 << 10));  // 25 MiB in all: more than any socket holds
  std::uint32_t last = 0;
  while (last < kFrames) {
    const nlohmann::json j = reader.next(image);
    last = j["meta"]["frame"].get<std::uint32_t>();
    ASSERT_EQ(image.size(), last == 0 ? 16U : 64U << 10U);
  }
  EXPECT_EQ(last, static_cast<std::uint32_t>(kFrames));
  EXPECT_EQ(server.counters().published, kFrames + 1U);
  EXPECT_GT(server.counters().dropped, 0U) << "the stalled viewer's frames were never replaced";
}

// A wall's displays take turns: frames of displays 0 and 1 wait while a big
// one of display 0 is written; display 1's goes next, not display 0's newer
// one (which, on a busy wall, would always be there first).
TEST(RelayServer, EveryDisplayOfAWallReachesASlowViewer) {
  Server server(ServerOptions{});
  Viewer v(server.port(), server.token());
  server.publish(frame(0, 0, 16));
  std::string image;
  (void)v.next(image);
  server.publish(frame(1, 0, 8U << 20U));  // written while the viewer does not read yet
  server.publish(frame(2, 1, 16));
  server.publish(frame(3, 0, 16));
  EXPECT_EQ(v.next(image)["meta"]["frame"], 1);
  EXPECT_EQ(v.next(image)["meta"]["display"], 1);
  EXPECT_EQ(v.next(image)["meta"]["frame"], 3);
}

// A viewer that leaves in the middle of a frame (its socket closed while
// the server writes to it): the server goes on serving the others.
TEST(RelayServer, AViewerThatLeavesMidFrameHarmsNoOne) {
  Server server(ServerOptions{});
  Viewer reader(server.port(), server.token());
  {
    Viewer leaver(server.port(), server.token());
    server.publish(frame(0, 0, 16));
    std::string image;
    (void)leaver.next(image);
    (void)reader.next(image);
    server.publish(frame(1, 0, 8U << 20U));  // 8 MiB: still being written when the socket closes
    beast::flat_buffer b;
    leaver.ws.read_some(b, 1024);
    beast::error_code ignored;
    leaver.ws.next_layer().close(ignored);
  }
  for (std::uint32_t f = 2; f <= 3; ++f)
    server.publish(frame(f, 0, 1000));
  std::string image;
  std::uint32_t last = 0;
  while (last < 3)
    last = reader.next(image)["meta"]["frame"].get<std::uint32_t>();
  EXPECT_EQ(image.size(), 1000U);
  EXPECT_EQ(get(server.port(), "/?token=" + server.token()), 200);
}

// Relays in a chain: B takes A's frames as a viewer of A (Upstream), and
// pushes everything it gets on to C's /feed; a viewer of C sees A's frame.
TEST(RelayChain, AFrameCrossesTwoRelays) {
  Server a(ServerOptions{}), b(ServerOptions{}), c(ServerOptions{});
  Feed to_c("ws://127.0.0.1:" + std::to_string(c.port()) + "/feed?token=" + c.token());
  b.on_publish([&to_c](const std::shared_ptr<const RelayFrame>& f) { to_c.offer(f); });
  Upstream from_a("ws://127.0.0.1:" + std::to_string(a.port()) + "/ws?token=" + a.token(), b);
  Viewer v(c.port(), c.token());
  a.publish(frame(5, 1, 3000));  // kept as A's latest: Upstream gets it whenever it joins
  std::string image;
  const nlohmann::json j = v.next(image);
  EXPECT_EQ(j["meta"]["frame"], 5);
  EXPECT_EQ(j["meta"]["display"], 1);
  ASSERT_EQ(image.size(), 3000U);
  EXPECT_EQ(static_cast<unsigned char>(image[0]), 5);
  EXPECT_GE(from_a.received(), 1U);
  EXPECT_THROW(Upstream("ws://127.0.0.1/ws", b), Error);
}

pipeline::Framebuffer gradient(int w, int h) {
  pipeline::Framebuffer fb;
  fb.reset(compositor::PixelFormat::rgba8, {0, 0, w, h}, 0, false);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      auto* p = fb.color.data() + 4 * (static_cast<std::size_t>(y) * w + x);
      p[0] = static_cast<std::byte>(x * 255 / w);
      p[1] = static_cast<std::byte>(y * 255 / h);
      p[2] = static_cast<std::byte>(128);
      p[3] = static_cast<std::byte>(255);
    }
  return fb;
}

// A RelaySink in another "process" feeds the server over /feed; a viewer
// gets the frame, and the JPEG decodes close to what was presented.
TEST(RelaySink, FeedsARelayAndTheImageSurvivesTheCodec) {
  Server server(ServerOptions{});
  Viewer v(server.port(), server.token());
  RelaySinkOptions o;
  o.encode = {Codec::jpeg, 90};
  o.vds_width = 128, o.vds_height = 96;
  o.displays = {{0, 0, 128, 96}};
  RelaySink sink(
      o, nullptr,
      {"ws://127.0.0.1:" + std::to_string(server.port()) + "/feed?token=" + server.token()});
  const pipeline::Framebuffer fb = gradient(128, 96);
  pipeline::FrameStats st;
  st.frame = 7;
  sink.annotate("render_ms", 3.5);
  sink.present(fb, st);
  std::string image;
  const nlohmann::json j = v.next(image);
  EXPECT_EQ(j["meta"]["frame"], 7);
  EXPECT_EQ(j["meta"]["codec"], "jpeg");
  EXPECT_DOUBLE_EQ(j["meta"]["notes"]["render_ms"].get<double>(), 3.5);
  EXPECT_EQ(j["meta"]["bytes"].get<std::size_t>(), image.size());
  Encoder e;
  std::vector<std::uint8_t> want, got;
  to_rgb8(fb, want);
  e.decode(std::vector<std::uint8_t>(image.begin(), image.end()), Codec::jpeg, 128, 96, got);
  EXPECT_GT(psnr(want, got), 30.0);
  EXPECT_THROW(Feed("http://x:1/feed"), Error);
  EXPECT_THROW(Feed("ws://nohostport/feed"), Error);
}

// A byte-rate budget the frames overrun: the sink lowers the JPEG quality
// frame by frame; with room to spare it climbs back, never past the one set.
TEST(RelaySink, ABudgetStepsTheQuality) {
  RelaySinkOptions o;
  o.encode = {Codec::jpeg, 80};
  o.budget_bytes_per_second = 1000;  // far below what noise at q80 takes
  RelaySink sink(o, nullptr);
  pipeline::Framebuffer fb;
  fb.reset(compositor::PixelFormat::rgba8, {0, 0, 256, 256}, 0, false);
  std::uint32_t x = 1;
  for (std::byte& b : fb.color) {
    x = x * 1664525U + 1013904223U;
    b = static_cast<std::byte>(x >> 24U);
  }
  pipeline::FrameStats st;
  for (std::uint64_t f = 1; f <= 20; ++f) {
    sink.present(fb, st);
    ASSERT_TRUE(sink.wait_encoded(f, Deadline::after(std::chrono::seconds(10))));
  }
  EXPECT_EQ(sink.quality(), 10);
  RelaySinkOptions wide = o;
  wide.budget_bytes_per_second = 1e12;
  RelaySink roomy(wide, nullptr);
  for (std::uint64_t f = 1; f <= 5; ++f) {
    roomy.present(fb, st);
    ASSERT_TRUE(roomy.wait_encoded(f, Deadline::after(std::chrono::seconds(10))));
  }
  EXPECT_EQ(roomy.quality(), 80);
}

TEST(RelayCodec, PngIsExactAndJpegQualityTradesBytesForError) {
  const pipeline::Framebuffer fb = gradient(200, 150);
  std::vector<std::uint8_t> rgb, back, small, large;
  to_rgb8(fb, rgb);
  Encoder e;
  std::vector<std::uint8_t> png;
  e.encode(rgb.data(), 200, 150, {Codec::png, 0}, png);
  e.decode(png, Codec::png, 200, 150, back);
  EXPECT_EQ(back, rgb);
  e.encode(rgb.data(), 200, 150, {Codec::jpeg, 30}, small);
  e.encode(rgb.data(), 200, 150, {Codec::jpeg, 95}, large);
  EXPECT_LT(small.size(), large.size());
  std::vector<std::uint8_t> a, b;
  e.decode(small, Codec::jpeg, 200, 150, a);
  e.decode(large, Codec::jpeg, 200, 150, b);
  EXPECT_LT(psnr(rgb, a), psnr(rgb, b));
  EXPECT_THROW(e.encode(rgb.data(), 200, 150, {Codec::jpeg, 0}, small), Error);
  EXPECT_THROW((void)parse_codec("webp"), Error);
}

TEST(RelayServer, ABadListenAddressIsNamed) {
  ServerOptions o;
  o.listen_on("10.1.2.3:8090");
  EXPECT_EQ(o.address, "10.1.2.3");
  EXPECT_EQ(o.port, 8090);
  for (const char* bad : {"8090", ":8090", "host:", "host:http", "host:70000", "host:-1"})
    EXPECT_THROW(o.listen_on(bad), Error) << bad;
  o.address = "not-an-address";
  try {
    Server s(o);
    ADD_FAILURE() << "listened on a bad address";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not-an-address"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tw::relay
