// detail::TerminalStream::push_bytes: bytes → LineFramer → $GTIMU, $GPFPD and
// #INSPVAXA parsers → sample and navigation queues and counters, as every live
// terminal link uses it; then the paced producer's frame()/finish() on a
// second stream.
// Input: one selector byte (max_line, queue capacity, chunk size), then bytes.
// Invariants: bytes counted exactly; every framed line is counted once, as
// lines_ok (nav_lines_ok of them navigation epochs) or as exactly one of the
// four rejection counters (their sum is lines_rejected); each queue holds
// min(its good lines, capacity) entries, the rest counted in
// dropped_queue_full (nav_dropped_queue_full for epochs); queued samples are
// sane and carry host times, queued epochs are sane and in stream order.
#include <chrono>
#include <cstdint>
#include <string_view>
#include <vector>

#include "fuzz_common.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "terminal_stream.hpp"

using namespace navcal;
using namespace navcal::drivers;
using namespace navcal::drivers::formats;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view in(reinterpret_cast<const char*>(data), size);
  const std::uint8_t sel = fuzz::take_byte(in);
  static constexpr std::size_t kMaxLines[] = {512, 24, 96, 4096};
  static constexpr std::size_t kCapacities[] = {4096, 3, 1, 0};
  const std::size_t max_line = kMaxLines[sel & 3], capacity = kCapacities[(sel >> 2) & 3];
  const std::size_t chunk = 1 + (sel >> 4) * 5;  // 1…76 bytes per read

  // What the framer makes of the stream (independent of chunking).
  LineFramer reference(max_line);
  std::uint64_t framed = 0, good = 0, good_nav = 0;
  std::vector<core::GpsTimeNs> nav_times;  // of the good epochs, in stream order
  const GpfpdStatusMap status_map = GpfpdStatusMap::defaults();
  reference.push(in, [&](std::string_view line) {
    ++framed;
    const detail::ParsedLine p = detail::parse_terminal_line(line, status_map);
    // The stream's dispatch agrees with the parsers it dispatches to.
    if (p.kind == detail::ParsedLine::Kind::Imu) FUZZ_CHECK(parse_gtimu(line).sample.has_value());
    if (p.kind == detail::ParsedLine::Kind::Rejected) FUZZ_CHECK(p.error != ParseError::None);
    if (p.kind == detail::ParsedLine::Kind::Nav) {
      FUZZ_CHECK(fuzz::sane_epoch(p.nav));
      nav_times.push_back(p.nav.t);
      ++good_nav;
    }
    good += p.kind != detail::ParsedLine::Kind::Rejected;
  });

  detail::TerminalStream ts("terminal fuzz", max_line, capacity);
  ts.begin();
  for (std::size_t i = 0; i < in.size(); i += chunk) {
    const LinkCounters before = ts.counters();
    ts.push_bytes(in.substr(i, chunk));
    const LinkCounters after = ts.counters();
    const std::uint64_t d_rej = after.lines_rejected - before.lines_rejected;
    const std::uint64_t d_parts = (after.checksum_errors - before.checksum_errors) + (after.malformed - before.malformed) +
                                  (after.overlong - before.overlong) +
                                  (after.unknown_sentences - before.unknown_sentences);
    FUZZ_CHECK(d_rej == d_parts);
  }
  const LinkCounters c = ts.counters();
  FUZZ_CHECK(c.bytes == in.size());
  FUZZ_CHECK(c.lines_rejected == c.checksum_errors + c.malformed + c.overlong + c.unknown_sentences);
  FUZZ_CHECK(c.overlong == reference.overlong());
  FUZZ_CHECK(c.lines_ok == good);
  FUZZ_CHECK(c.nav_lines_ok == good_nav);
  FUZZ_CHECK(c.lines_ok + c.lines_rejected == framed + reference.overlong());
  const std::uint64_t imu_ok = c.lines_ok - c.nav_lines_ok;
  const std::uint64_t queued = imu_ok < capacity ? imu_ok : capacity;
  const std::uint64_t queued_nav = c.nav_lines_ok < capacity ? c.nav_lines_ok : capacity;
  FUZZ_CHECK(c.nav_dropped_queue_full == c.nav_lines_ok - queued_nav);
  FUZZ_CHECK(c.dropped_queue_full == (imu_ok - queued) + c.nav_dropped_queue_full);
  std::uint64_t drained = 0;
  while (auto s = ts.next(std::chrono::milliseconds(0))) {
    FUZZ_CHECK(fuzz::sane_sample(*s));
    FUZZ_CHECK(s->host_steady_ns != 0 && s->host_system_ns != 0);
    ++drained;
  }
  FUZZ_CHECK(drained == queued);
  // The newest `queued_nav` epochs remain, in stream order.
  std::uint64_t drained_nav = 0;
  while (auto e = ts.next_nav(std::chrono::milliseconds(0))) {
    FUZZ_CHECK(fuzz::sane_epoch(*e));
    FUZZ_CHECK(e->t == nav_times[nav_times.size() - queued_nav + drained_nav]);
    ++drained_nav;
  }
  FUZZ_CHECK(drained_nav == queued_nav);

  // The file-replay path: frame() + finish(), samples delivered by the caller.
  detail::TerminalStream replay("replay fuzz", max_line, capacity);
  replay.begin();
  std::uint64_t delivered = 0, delivered_nav = 0;
  const auto on_sample = [&](const core::ImuSample& s) {
    FUZZ_CHECK(fuzz::sane_sample(s));
    replay.deliver(s, detail::TerminalStream::WhenFull::DropOldest);
    ++delivered;
  };
  const auto on_nav = [&](const core::NavEpoch& e) {
    FUZZ_CHECK(fuzz::sane_epoch(e));
    replay.deliver(e, detail::TerminalStream::WhenFull::DropOldest);
    ++delivered_nav;
  };
  for (std::size_t i = 0; i < in.size(); i += chunk) {
    replay.count_bytes(in.substr(i, chunk).size());
    replay.frame(in.substr(i, chunk), on_sample, on_nav);
  }
  replay.finish(on_sample, on_nav);
  const LinkCounters r = replay.counters();
  FUZZ_CHECK(r.bytes == in.size());
  FUZZ_CHECK(r.lines_ok == delivered + delivered_nav);
  FUZZ_CHECK(r.nav_lines_ok == delivered_nav);
  FUZZ_CHECK(r.nav_lines_ok >= c.nav_lines_ok);
  FUZZ_CHECK(r.lines_rejected == r.checksum_errors + r.malformed + r.overlong + r.unknown_sentences);
  FUZZ_CHECK(r.lines_ok >= c.lines_ok);  // finish() may add the unterminated last line
  ts.end("fuzz done");
  replay.end("fuzz done");
  return 0;
}
