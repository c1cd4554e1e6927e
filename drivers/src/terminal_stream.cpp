#include "terminal_stream.hpp"

#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/formats/novatel.hpp"

namespace navcal::drivers::detail {

namespace {

std::int64_t now_ns(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
std::int64_t now_ns(std::chrono::system_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

ParsedLine rejected(formats::ParseError e) {
  ParsedLine p;
  p.error = e;
  return p;
}

}  // namespace

ParsedLine parse_terminal_line(std::string_view line, const formats::GpfpdStatusMap& status_map) {
  using formats::ParseError;
  ParsedLine p;
  if (!line.empty() && line.front() == '#') {
    const auto log = formats::check_novatel(line);
    if (!log) return rejected(log.fault.error);
    if (log->name != "INSPVAXA") return rejected(ParseError::WrongSentence);
    auto e = formats::parse_inspvax(*log);
    if (!e) return rejected(e.fault.error);
    p.kind = ParsedLine::Kind::Nav;
    p.nav = *e;
    return p;
  }
  const auto imu = [&](const formats::GtimuParse& r) {
    if (!r.sample) return rejected(r.error);
    p.kind = ParsedLine::Kind::Imu;
    p.imu = *r.sample;
    return p;
  };
  // The high-rate sentence first, checked once (parse_gtimu checks the frame itself).
  if (line.substr(0, 7) == "$GTIMU,") return imu(formats::parse_gtimu(line));
  const formats::Checked c = formats::check_nmea(line);
  if (c.error != ParseError::None) return rejected(c.error);
  switch (formats::nmea_sentence_type(c.body)) {
    case formats::NmeaSentence::Gtimu: return imu(formats::parse_gtimu(line));  // "$GTIMU" without fields
    case formats::NmeaSentence::Gpfpd: {  // any talker "xxFPD": only "GPFPD" parses, others are WrongSentence
      auto r = formats::parse_gpfpd_body(c.body, status_map);
      if (!r) return rejected(r.fault.error);
      p.kind = ParsedLine::Kind::Nav;
      p.nav = r->epoch;
      return p;
    }
    default: return rejected(ParseError::WrongSentence);
  }
}

TerminalStream::TerminalStream(std::string name, std::size_t max_line, std::size_t queue_capacity,
                               const formats::GpfpdStatusMap& gpfpd_status)
    : max_line_(max_line),
      queue_capacity_(queue_capacity),
      gpfpd_status_(gpfpd_status),
      framer_(max_line),
      name_(std::move(name)) {}

std::string TerminalStream::name() const {
  std::lock_guard lk(mu_);
  return name_;
}

void TerminalStream::set_name(std::string name) {
  std::lock_guard lk(mu_);
  name_ = std::move(name);
}

void TerminalStream::begin() {
  framer_ = formats::LineFramer(max_line_);
  framer_overlong_seen_ = 0;
  std::lock_guard lk(mu_);
  opened_ = true;
  ended_ = false;
  end_reason_.clear();
}

void TerminalStream::reset_framer() {
  count_overlong();
  framer_ = formats::LineFramer(max_line_);
  framer_overlong_seen_ = 0;
}

bool TerminalStream::live() const {
  std::lock_guard lk(mu_);
  return opened_ && !ended_;
}

void TerminalStream::enqueue_locked(const core::ImuSample& s) {
  ++counters_.lines_ok;
  if (queue_capacity_ == 0) {
    ++counters_.dropped_queue_full;
    return;
  }
  if (queue_.size() >= queue_capacity_) {
    queue_.pop_front();  // keep the newest: a consumer that fell behind wants the present
    ++counters_.dropped_queue_full;
  }
  queue_.push_back(s);
}

void TerminalStream::enqueue_locked(const core::NavEpoch& e) {
  ++counters_.lines_ok;
  ++counters_.nav_lines_ok;
  if (queue_capacity_ == 0) {
    ++counters_.dropped_queue_full;
    ++counters_.nav_dropped_queue_full;
    return;
  }
  if (nav_queue_.size() >= queue_capacity_) {
    nav_queue_.pop_front();  // as for samples: keep the newest
    ++counters_.dropped_queue_full;
    ++counters_.nav_dropped_queue_full;
  }
  nav_queue_.push_back(e);
}

// lines_rejected is the sum of the four rejection counters below; a sample
// dropped because the queue was full was a good line (lines_ok) and is
// counted only in dropped_queue_full.
void TerminalStream::count_rejection_locked(formats::ParseError e) {
  ++counters_.lines_rejected;
  switch (e) {
    case formats::ParseError::NoChecksum:
    case formats::ParseError::BadChecksum: ++counters_.checksum_errors; break;
    case formats::ParseError::NoStart:  // a '#' line: another protocol (e.g. NovAtel ASCII)
    case formats::ParseError::WrongSentence: ++counters_.unknown_sentences; break;
    default: ++counters_.malformed; break;
  }
}

void TerminalStream::count_rejection(formats::ParseError e) {
  std::lock_guard lk(mu_);
  count_rejection_locked(e);
}

void TerminalStream::count_overlong() {
  const std::uint64_t ov = framer_.overlong();
  if (ov == framer_overlong_seen_) return;
  std::lock_guard lk(mu_);
  counters_.overlong += ov - framer_overlong_seen_;
  counters_.lines_rejected += ov - framer_overlong_seen_;
  framer_overlong_seen_ = ov;
}

void TerminalStream::push_bytes(std::string_view bytes) {
  const std::int64_t steady = now_ns(std::chrono::steady_clock::now());
  const std::int64_t system = now_ns(std::chrono::system_clock::now());
  std::lock_guard lk(mu_);
  counters_.bytes += bytes.size();
  bool pushed = false;
  framer_.push(bytes, [&](std::string_view line) {
    ParsedLine p = parse_terminal_line(line, gpfpd_status_);
    switch (p.kind) {
      case ParsedLine::Kind::Imu:
        p.imu.host_steady_ns = steady;
        p.imu.host_system_ns = system;
        enqueue_locked(p.imu);
        pushed = pushed || queue_capacity_ > 0;
        break;
      case ParsedLine::Kind::Nav:
        p.nav.host_steady_ns = steady;
        p.nav.host_system_ns = system;
        enqueue_locked(p.nav);
        pushed = pushed || queue_capacity_ > 0;
        break;
      case ParsedLine::Kind::Rejected: count_rejection_locked(p.error); break;
    }
  });
  const std::uint64_t ov = framer_.overlong();
  if (ov != framer_overlong_seen_) {
    counters_.overlong += ov - framer_overlong_seen_;
    counters_.lines_rejected += ov - framer_overlong_seen_;
    framer_overlong_seen_ = ov;
  }
  if (pushed) cv_.notify_all();
}

void TerminalStream::count_bytes(std::size_t n) {
  std::lock_guard lk(mu_);
  counters_.bytes += n;
}

bool TerminalStream::deliver(core::ImuSample s, WhenFull when_full) {
  {
    std::unique_lock lk(mu_);
    if (when_full == WhenFull::Wait && queue_capacity_ > 0)
      room_cv_.wait(lk, [&] { return queue_.size() < queue_capacity_ || ended_; });
    if (ended_) return false;
    s.host_steady_ns = now_ns(std::chrono::steady_clock::now());
    s.host_system_ns = now_ns(std::chrono::system_clock::now());
    enqueue_locked(s);
  }
  cv_.notify_all();
  return true;
}

bool TerminalStream::deliver(core::NavEpoch e, WhenFull when_full) {
  {
    std::unique_lock lk(mu_);
    if (when_full == WhenFull::Wait && queue_capacity_ > 0)
      room_cv_.wait(lk, [&] { return nav_queue_.size() < queue_capacity_ || ended_; });
    if (ended_) return false;
    e.host_steady_ns = now_ns(std::chrono::steady_clock::now());
    e.host_system_ns = now_ns(std::chrono::system_clock::now());
    enqueue_locked(e);
  }
  cv_.notify_all();
  return true;
}

bool TerminalStream::wait_until(std::chrono::steady_clock::time_point t) {
  std::unique_lock lk(mu_);
  return !room_cv_.wait_until(lk, t, [&] { return ended_; });
}

void TerminalStream::end(const std::string& reason) {
  {
    std::lock_guard lk(mu_);
    if (!ended_) {
      ended_ = true;
      end_reason_ = reason;
    }
  }
  cv_.notify_all();
  room_cv_.notify_all();
}

template <class T>
std::optional<T> TerminalStream::next_from(std::deque<T>& q, std::chrono::milliseconds timeout) {
  std::unique_lock lk(mu_);
  if (!opened_ && q.empty()) throw DeviceError(name_, "link is not open (call open() first)");
  cv_.wait_for(lk, timeout, [&] { return !q.empty() || ended_; });
  if (!q.empty()) {
    T v = q.front();
    q.pop_front();
    lk.unlock();
    room_cv_.notify_all();
    return v;
  }
  if (ended_) throw DeviceError(name_, end_reason_);
  return std::nullopt;
}

std::optional<core::ImuSample> TerminalStream::next(std::chrono::milliseconds timeout) { return next_from(queue_, timeout); }

std::optional<core::NavEpoch> TerminalStream::next_nav(std::chrono::milliseconds timeout) {
  return next_from(nav_queue_, timeout);
}

void TerminalStream::discard() {
  {
    std::lock_guard lk(mu_);
    queue_.clear();
    nav_queue_.clear();
  }
  room_cv_.notify_all();
}

LinkCounters TerminalStream::counters() const {
  std::lock_guard lk(mu_);
  return counters_;
}

}  // namespace navcal::drivers::detail
