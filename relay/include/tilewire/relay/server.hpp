// The image relay server: serves the viewer page and the live frames to any
// number of browsers over HTTP and WebSocket (Boost.Beast), and takes frames
// from display sinks in this process (publish) or from other processes and
// relays (the /feed WebSocket). Loosely coupled by construction: publish()
// never blocks, each viewer holds at most the newest frame of each display
// it has not been sent yet (older ones are dropped), and a viewer that
// stalls, leaves or sends garbage affects no one else.
//
// Safe by default: listens on 127.0.0.1 unless told otherwise, every request
// needs the access token (random unless given), the only files are the
// page's own (compiled in: nothing is read from disk), and bad requests get
// a status and a closed connection.
//
//   GET /?token=T          the viewer page
//   GET /ws?token=T        WebSocket: frames out (a JSON text message, then
//                          the image as a binary one), steering in
//                          ({"type": "view", "azimuth": deg, "elevation": deg})
//   GET /feed?token=T      WebSocket: frames in, in the same pairs
//   GET /stats?token=T     the counters as JSON
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tilewire/core/clock.hpp"

namespace tw::relay {

// One display's frame, encoded, with what the page shows beside it.
struct RelayFrame {
  std::uint32_t frame = 0;
  std::int32_t display = 0;
  std::string meta;                 // a JSON object (RelaySink writes it)
  std::vector<std::uint8_t> image;  // JPEG or PNG, as meta says
};

struct ServerOptions {
  std::string address = "127.0.0.1";
  std::uint16_t port = 0;  // 0: a free port (port() says which)
  std::string token;       // empty: 128 random bits, in hex
  int max_viewers = 64;
  std::size_t max_frame_bytes = 64U << 20U;  // largest image a feed may send
  // "ADDRESS:PORT" (port 0: any) into address and port; throws tw::Error
  // naming the text when it is not that.
  void listen_on(const std::string& address_port);
};

// The view a viewer asked for last (steering); seq counts requests, 0: none.
struct View {
  double azimuth = 0, elevation = 0;
  std::uint64_t seq = 0;
};

struct ServerCounters {
  int viewers = 0, feeds = 0;
  std::uint64_t published = 0;   // frames in
  std::uint64_t sent = 0;        // frames out, summed over viewers
  std::uint64_t dropped = 0;     // replaced by a newer one before a viewer took them
  std::uint64_t bytes_sent = 0;  // image bytes out
  std::uint64_t refused = 0;     // requests answered with an error status
};

class Server {
 public:
  // Binds and starts serving on a thread of its own (throws tw::Error
  // naming the address when it cannot).
  explicit Server(ServerOptions options);
  ~Server();  // closes every connection and stops
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const noexcept;
  const std::string& token() const noexcept;
  const std::string& address() const noexcept;
  std::string url() const;  // http://address:port/?token=...

  // Any thread; never blocks. Each viewer gets it unless a newer frame of
  // the same display arrives first.
  void publish(std::shared_ptr<const RelayFrame> frame);
  // Called with every frame published (on the server's thread or the
  // publisher's): must not block. For a relay that forwards (tw-relay).
  void on_publish(std::function<void(const std::shared_ptr<const RelayFrame>&)> f);

  View view() const;
  // Waits until a view request newer than `seq` arrived (false: deadline).
  bool wait_view(std::uint64_t seq, Deadline d, View& out) const;
  ServerCounters counters() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace tw::relay
