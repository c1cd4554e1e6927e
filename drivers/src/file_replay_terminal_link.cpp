#include "navcal/drivers/file_replay_terminal_link.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <thread>
#include <vector>

#include "navcal/drivers/device_error.hpp"
#include "terminal_stream.hpp"

namespace navcal::drivers {

struct FileReplayTerminalLink::Impl {
  FileReplayTerminalLinkConfig cfg;
  std::string name;

  // The replay thread's while it runs; open() only when none runs.
  std::ifstream in;
  std::thread player;

  // Framing, parsing, the queue and the counters, shared with next_imu() callers.
  detail::TerminalStream stream;

  explicit Impl(FileReplayTerminalLinkConfig c)
      : cfg(std::move(c)), name("terminal replay " + cfg.path), stream(name, cfg.max_line, cfg.queue_capacity, cfg.gpfpd_status) {}

  // Pacing state of one pass.
  bool anchored = false;
  core::GpsTimeNs anchor_device = 0, last_device = 0;
  std::chrono::steady_clock::time_point anchor_host;
  std::uint64_t delivered = 0, delivered_nav = 0;

  void count(const core::ImuSample&) { ++delivered; }
  void count(const core::NavEpoch&) { ++delivered_nav; }
  // "12 samples", or "12 samples and 3 navigation epochs" when the file had some.
  std::string delivered_text() const {
    std::string s = std::to_string(delivered) + " samples";
    if (delivered_nav > 0) s += " and " + std::to_string(delivered_nav) + " navigation epochs";
    return s;
  }

  // Waits for the due time of device time tag `t`, then queues `item` (a
  // sample or an epoch: both kinds share one timeline). False when the stream
  // ended meanwhile (close()).
  template <class Item>
  bool play(core::GpsTimeNs t, const Item& item) {
    using namespace std::chrono;
    if (cfg.speed == 0.0) {
      if (!stream.deliver(item, detail::TerminalStream::WhenFull::Wait)) return false;
      count(item);
      return true;
    }
    const std::int64_t max_gap_ns = cfg.max_gap_ms * 1'000'000;
    if (!anchored || t < last_device || t - last_device > max_gap_ns) {
      anchored = true;
      anchor_device = t;
      anchor_host = steady_clock::now();
    }
    last_device = t;
    const duration<double, std::nano> offset(static_cast<double>(t - anchor_device) / cfg.speed);
    const auto due = anchor_host + duration_cast<steady_clock::duration>(offset);
    if (due > steady_clock::now() && !stream.wait_until(due)) return false;
    if (!stream.deliver(item, detail::TerminalStream::WhenFull::DropOldest)) return false;
    count(item);
    return true;
  }

  void run() {
    std::vector<char> buf(64 * 1024);
    bool stopped = false;
    auto on_sample = [&](const core::ImuSample& s) {
      if (!stopped && !play(s.device_time_ns, s)) stopped = true;
    };
    auto on_nav = [&](const core::NavEpoch& e) {
      if (!stopped && !play(e.t, e)) stopped = true;
    };
    while (!stopped) {
      in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      const auto n = static_cast<std::size_t>(in.gcount());
      if (n > 0) {
        stream.count_bytes(n);
        stream.frame(std::string_view(buf.data(), n), on_sample, on_nav);
      }
      if (!in) break;  // end of file, or a read error (below)
    }
    if (stopped) return;  // closed by the station: that reason is already set
    if (in.bad()) {
      stream.end("replay failed (read error after " + delivered_text() + ": " + std::strerror(errno) + ")");
      return;
    }
    stream.finish(on_sample, on_nav);  // a last line without a newline
    if (stopped) return;
    stream.end("replay ended (end of file after " + delivered_text() + ")");
  }

  void join_player() {
    if (player.joinable()) player.join();
  }
};

FileReplayTerminalLink::FileReplayTerminalLink(FileReplayTerminalLinkConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

FileReplayTerminalLink::~FileReplayTerminalLink() { close(); }

std::string FileReplayTerminalLink::name() const { return impl_->name; }

void FileReplayTerminalLink::open() {
  auto& d = *impl_;
  if (d.stream.live()) return;  // already replaying
  d.join_player();  // a previous pass has finished or is finishing
  if (!std::isfinite(d.cfg.speed) || d.cfg.speed < 0.0)
    throw DeviceError(d.name, "cannot replay (speed must be a finite number ≥ 0; 0 = no pacing)");
  if (d.cfg.max_gap_ms < 0) throw DeviceError(d.name, "cannot replay (max_gap_ms must be ≥ 0)");
  d.in = std::ifstream();
  errno = 0;
  d.in.open(d.cfg.path, std::ios::binary);
  if (!d.in) {
    const int err = errno;
    throw DeviceError(d.name, std::string("cannot open the file (") + (err ? std::strerror(err) : "unknown error") + ")");
  }
  d.anchored = false;
  d.delivered = 0;
  d.delivered_nav = 0;
  d.stream.begin();
  d.player = std::thread([&d] { d.run(); });
}

void FileReplayTerminalLink::close() noexcept {
  auto& d = *impl_;
  // Ending the stream first wakes the player from its pacing or full-queue wait.
  d.stream.end("link closed by the station");
  d.join_player();
  d.in.close();
}

std::optional<core::ImuSample> FileReplayTerminalLink::next_imu(std::chrono::milliseconds timeout) {
  return impl_->stream.next(timeout);
}

std::optional<core::NavEpoch> FileReplayTerminalLink::next_nav(std::chrono::milliseconds timeout) {
  return impl_->stream.next_nav(timeout);
}

void FileReplayTerminalLink::discard_pending() { impl_->stream.discard(); }

LinkCounters FileReplayTerminalLink::counters() const { return impl_->stream.counters(); }

}  // namespace navcal::drivers
