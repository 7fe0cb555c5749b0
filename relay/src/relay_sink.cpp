// RelaySink's encoder thread and the meta it writes beside each image
// (relay_sink.hpp).
#include "tilewire/relay/relay_sink.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/error.hpp"

namespace tw::relay {

RelaySink::RelaySink(RelaySinkOptions options, Server* local, const std::vector<std::string>& feeds)
    : options_(std::move(options)), local_(local), quality_(options_.encode.quality) {
  for (const std::string& url : feeds)
    feeds_.push_back(std::make_unique<Feed>(url));
  thread_ = std::thread([this] { run(); });
}

std::vector<std::string> RelaySink::unreached_feeds() const {
  std::vector<std::string> out;
  for (const auto& feed : feeds_)
    if (feed->sent() == 0)
      if (std::string e = feed->last_error(); !e.empty()) out.push_back(feed->url() + ": " + e);
  return out;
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
int RelaySink::quality() const {
  const std::lock_guard<std::mutex> lock(mu_);
  return quality_;
}
bool RelaySink::wait_encoded(std::uint64_t n, Deadline d) const {
  std::unique_lock<std::mutex> lock(mu_);
  return encoded_cv_.wait_for(
      lock, std::chrono::nanoseconds(std::max<std::int64_t>(0, d.at_ns() - now_ns())),
      [&] { return encoded_ >= n; });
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
      if (!have_) return;  // stopping, and the last frame presented is out
      std::swap(pending_, encoding_);
      have_ = false;
    }
    const pipeline::Framebuffer& fb = encoding_.fb;
    auto f = std::make_shared<RelayFrame>();
    f->frame = encoding_.stats.frame;
    f->display = fb.display;
    // The budget: the frame rate from the presents' spacing, the quality
    // stepped so the bytes per frame stay near budget / rate.
    const bool budgeted =
        options_.budget_bytes_per_second > 0 && options_.encode.codec == Codec::jpeg;
    if (budgeted && last_presented_ms_ > 0) {
      const double dt =
          std::max<double>(1, static_cast<double>(encoding_.presented_ms - last_presented_ms_));
      const double rate = std::clamp(1000.0 / dt, 1.0, 120.0);
      fps_ = fps_ == 0 ? rate : 0.8 * fps_ + 0.2 * rate;
    }
    last_presented_ms_ = encoding_.presented_ms;
    EncodeOptions eo = options_.encode;
    {
      const std::lock_guard<std::mutex> lock(mu_);
      eo.quality = quality_;
    }
    const std::int64_t t0 = now_ns();
    try {
      to_rgb8(fb, rgb);
      encoder.encode(rgb.data(), fb.rect.w, fb.rect.h, eo, f->image);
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
    m["quality"] = eo.quality;
    if (budgeted) m["budget_bytes_per_second"] = options_.budget_bytes_per_second;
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
    const std::size_t f_bytes = f->image.size();
    std::shared_ptr<const RelayFrame> frame = std::move(f);
    if (local_ != nullptr) local_->publish(frame);
    for (const auto& feed : feeds_)
      feed->offer(frame);
    {
      const std::lock_guard<std::mutex> lock(mu_);
      ++encoded_;
      if (budgeted && fps_ > 0) {
        const double target = options_.budget_bytes_per_second / fps_;
        const auto bytes = static_cast<double>(f_bytes);
        if (bytes > 1.1 * target)
          quality_ = std::max(10, quality_ - 5);
        else if (bytes < 0.8 * target)
          quality_ = std::min(options_.encode.quality, quality_ + 5);
      }
    }
    encoded_cv_.notify_all();
  }
}

}  // namespace tw::relay
