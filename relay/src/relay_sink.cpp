// RelaySink's encoder thread and the meta it writes beside each image
// (relay_sink.hpp).
#include "tilewire/relay/relay_sink.hpp"

#include <nlohmann/json.hpp>

#include <chrono>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/error.hpp"

namespace tw::relay {

RelaySink::RelaySink(RelaySinkOptions options, Server* local, const std::vector<std::string>& feeds)
    : options_(std::move(options)), local_(local) {
  for (const std::string& url : feeds)
    feeds_.push_back(std::make_unique<Feed>(url));
  thread_ = std::thread([this] { run(); });
}

RelaySink::~RelaySink() {
  {
    const std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void RelaySink::present(const pipeline::Framebuffer& fb, const pipeline::FrameStats& stats) {
  const auto wall = std::chrono::duration_cast<std::chrono::milliseconds>(
                        std::chrono::system_clock::now().time_since_epoch())
                        .count();
  {
    const std::lock_guard<std::mutex> lock(mu_);
    if (have_) ++dropped_;  // the encoder never got to the previous one
    // Copies into buffers that keep their capacity: no allocation once warm.
    pending_.fb.format = fb.format;
    pending_.fb.rect = fb.rect;
    pending_.fb.display = fb.display;
    pending_.fb.color.assign(fb.color.begin(), fb.color.end());
    pending_.stats = stats;
    pending_.notes = notes_;
    pending_.presented_ms = wall;
    have_ = true;
    ++presented_;
  }
  wake_.notify_one();
}

void RelaySink::annotate(const std::string& key, double value) {
  const std::lock_guard<std::mutex> lock(mu_);
  notes_[key] = value;
}

std::uint64_t RelaySink::presented() const {
  const std::lock_guard<std::mutex> lock(mu_);
  return presented_;
}
std::uint64_t RelaySink::encoded() const {
  const std::lock_guard<std::mutex> lock(mu_);
  return encoded_;
}
std::uint64_t RelaySink::dropped() const {
  const std::lock_guard<std::mutex> lock(mu_);
  return dropped_;
}

namespace {
double ms(std::int64_t ns) {
  return static_cast<double>(ns) / 1e6;
}
}  // namespace

void RelaySink::run() {
  Encoder encoder;
  std::vector<std::uint8_t> rgb;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      wake_.wait(lock, [&] { return have_ || stop_; });
      if (stop_) return;
      std::swap(pending_, encoding_);
      have_ = false;
    }
    const pipeline::Framebuffer& fb = encoding_.fb;
    auto f = std::make_shared<RelayFrame>();
    f->frame = encoding_.stats.frame;
    f->display = fb.display;
    const std::int64_t t0 = now_ns();
    try {
      to_rgb8(fb, rgb);
      encoder.encode(rgb.data(), fb.rect.w, fb.rect.h, options_.encode, f->image);
    } catch (const Error&) {
      continue;  // a frame the codec refuses is not shown; the pipeline goes on
    }
    const std::int64_t t1 = now_ns();
    const pipeline::FrameStats& st = encoding_.stats;
    nlohmann::json m;
    m["frame"] = f->frame;
    m["display"] = f->display;
    m["rect"] = {fb.rect.x, fb.rect.y, fb.rect.w, fb.rect.h};
    m["vds"] = {options_.vds_width, options_.vds_height};
    auto& walls = m["displays"] = nlohmann::json::array();
    for (const pipeline::Rect& r : options_.displays)
      walls.push_back({r.x, r.y, r.w, r.h});
    m["codec"] = codec_name(options_.encode.codec);
    m["mime"] = codec_mime(options_.encode.codec);
    m["quality"] = options_.encode.quality;
    m["bytes"] = f->image.size();
    m["encode_ms"] = ms(t1 - t0);
    m["presented_ms"] = encoding_.presented_ms;
    m["format"] = compositor::format_name(fb.format);
    auto& t = m["times_ms"];
    t["exchange"] = ms(st.exchange_ns);
    t["route"] = ms(st.route_ns);
    t["composite"] = ms(st.composite_ns);
    t["display"] = ms(st.display_ns);
    t["total"] = ms(st.total_ns);
    for (const auto& [key, value] : encoding_.notes)
      m["notes"][key] = value;
    f->meta = m.dump();
    std::shared_ptr<const RelayFrame> frame = std::move(f);
    if (local_ != nullptr) local_->publish(frame);
    for (const auto& feed : feeds_)
      feed->offer(frame);
    const std::lock_guard<std::mutex> lock(mu_);
    ++encoded_;
  }
}

}  // namespace tw::relay
