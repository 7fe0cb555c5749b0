// Parsing of transport URIs.
#include <charconv>
#include <cstdlib>
#include <string>

#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/status.hpp"
#include "tilewire/verbs/uri.hpp"

namespace tw::verbs {

std::string_view transport_name(Transport t) noexcept {
  switch (t) {
    case Transport::ibverbs:
      return "ibverbs";
    case Transport::shm:
      return "shm";
    case Transport::loopback:
      return "loop";
    case Transport::automatic:
      return "auto";
  }
  return "?";
}

namespace {
int parse_number(std::string_view uri, std::string_view part, std::string_view what, int lo,
                 int hi) {
  int v = 0;
  const auto* end = part.data() + part.size();
  auto [p, ec] = std::from_chars(part.data(), end, v);
  if (part.empty() || ec != std::errc{} || p != end || v < lo || v > hi) {
    throw Error("bad transport URI '" + std::string(uri) + "': " + std::string(what) + " '" +
                std::string(part) + "' is not a number in " + std::to_string(lo) + ".." +
                std::to_string(hi));
  }
  return v;
}
// One rail: "<device>[:<port>[:<gid-index>]]".
void parse_rail(std::string_view text, std::string_view rest, Uri& u) {
  auto next = [&rest]() {
    const auto colon = rest.find(':');
    std::string_view part = rest.substr(0, colon);
    rest = colon == std::string_view::npos ? std::string_view{} : rest.substr(colon + 1);
    return part;
  };
  const bool has_port = rest.find(':') != std::string_view::npos;
  u.device = std::string(next());
  if (has_port) {
    const bool has_gid = rest.find(':') != std::string_view::npos;
    u.port = static_cast<std::uint8_t>(parse_number(text, next(), "port", 1, 255));
    if (has_gid) u.gid_index = parse_number(text, next(), "GID index", 0, 65535);
    if (!rest.empty()) {
      throw Error("bad transport URI '" + std::string(text) + "': unexpected '" +
                  std::string(rest) + "' after the GID index");
    }
  }
}
}  // namespace

Uri Uri::parse(std::string_view text) {
  Uri u;
  if (text == "shm") {
    u.transport = Transport::shm;
    return u;
  }
  if (text == "loop") {
    u.transport = Transport::loopback;
    return u;
  }
  if (text == "auto") return u;
  constexpr std::string_view kPrefix = "ibverbs";
  if (text.substr(0, kPrefix.size()) != kPrefix ||
      (text.size() > kPrefix.size() && text[kPrefix.size()] != ':')) {
    throw Error("bad transport URI '" + std::string(text) +
                "': expected 'shm', 'loop', 'auto' or 'ibverbs:<device>[:<port>[:<gid-index>]]'");
  }
  u.transport = Transport::ibverbs;
  std::string_view all = text.size() > kPrefix.size() ? text.substr(kPrefix.size() + 1) : "";
  for (std::size_t rail = 0;; ++rail) {
    const auto plus = all.find('+');
    Uri& r = rail == 0 ? u : u.more_rails.emplace_back();
    r.transport = Transport::ibverbs;
    parse_rail(text, all.substr(0, plus), r);
    if (plus == std::string_view::npos) break;
    all = all.substr(plus + 1);
    if (rail + 2 > kMaxRails) {
      throw Error("bad transport URI '" + std::string(text) + "': more than " +
                  std::to_string(kMaxRails) + " rails");
    }
  }
  for (const Uri& r : u.more_rails) {
    if (u.device.empty() || r.device.empty()) {
      throw Error("bad transport URI '" + std::string(text) +
                  "': every rail needs its device named (ibverbs:<device>+<device>)");
    }
    if (r.device == u.device && r.port == u.port) {
      throw Error("bad transport URI '" + std::string(text) + "': rail " + r.device + " port " +
                  std::to_string(r.port) + " is named twice");
    }
  }
  return u;
}

std::string Uri::to_string() const {
  if (transport != Transport::ibverbs) return std::string(transport_name(transport));
  std::string s = "ibverbs:" + device + ":" + std::to_string(port);
  if (gid_index) s += ":" + std::to_string(*gid_index);
  for (const Uri& r : more_rails) {
    s += "+" + r.device + ":" + std::to_string(r.port);
    if (r.gid_index) s += ":" + std::to_string(*r.gid_index);
  }
  return s;
}

std::string default_transport_uri() {
  return core::knob_text_or("TW_TRANSPORT", "auto");
}

}  // namespace tw::verbs
