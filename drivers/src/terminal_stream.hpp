#pragma once
// Private to navcal::drivers: what every terminal link shares once bytes have
// been read — framing with LineFramer, parsing ($GTIMU into the sample queue;
// $GPFPD and NovAtel #INSPVAXA into the navigation queue), the samples with
// the host steady/system times of reception, the rejection counters, and the
// end-of-stream state that next()/next_nav() report after their queue drains.
// No I/O here: each link (TCP client, TCP server, serial port, file replay)
// feeds it the bytes it reads, from one producer thread.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/terminal_link.hpp"

namespace navcal::drivers::detail {

/// One framed line, parsed: an IMU sample, a navigation epoch, or why it was
/// rejected.
struct ParsedLine {
  enum class Kind : std::uint8_t { Imu, Nav, Rejected };
  Kind kind = Kind::Rejected;
  core::ImuSample imu;
  core::NavEpoch nav;
  formats::ParseError error = formats::ParseError::None;
};

/// $GTIMU → Imu; $GPFPD (with `status_map`) and #INSPVAXA → Nav; anything else
/// Rejected with the reason (a well-formed sentence or log of another kind:
/// WrongSentence). `line` as LineFramer passes it (no terminator).
ParsedLine parse_terminal_line(std::string_view line, const formats::GpfpdStatusMap& status_map);

class TerminalStream {
 public:
  /// `name` prefixes every DeviceError ("terminal 127.0.0.1:5000");
  /// `max_line` is the framer's length cap [bytes]; `queue_capacity` the
  /// samples held before the oldest are dropped (counted), and as many
  /// navigation epochs in their own queue; `gpfpd_status` reads the $GPFPD
  /// status byte.
  TerminalStream(std::string name, std::size_t max_line, std::size_t queue_capacity,
                 const formats::GpfpdStatusMap& gpfpd_status = formats::GpfpdStatusMap::defaults());

  std::string name() const;
  /// For a link whose name is only known once open (a server's bound port).
  void set_name(std::string name);

  /// A new connection or pass begins: a fresh framer (a partial line left by
  /// the previous one is dropped), the end state cleared, the link marked
  /// open. Queued samples and counters are kept. Call with no producer running.
  void begin();
  /// A fresh framer only (producer thread): a connection was replaced without
  /// the stream ending.
  void reset_framer();
  /// open() succeeded and the stream has not ended since.
  bool live() const;

  // ---- Live links: bytes as they arrive ------------------------------------

  /// Frames, parses and queues `bytes`. Every sample in the chunk gets the
  /// same host times: the lines arrived together. (core::NavEpoch has no
  /// host-time fields: epochs are queued with their device time tag only.)
  /// Producer thread only.
  void push_bytes(std::string_view bytes);

  // ---- Paced producers (file replay): lines framed, then delivered later ----

  /// Counts `n` bytes read.
  void count_bytes(std::size_t n);
  /// Frames `bytes`; each good $GTIMU sample goes to `on_sample(const
  /// core::ImuSample&)`, each good $GPFPD / #INSPVAXA epoch to `on_nav(const
  /// core::NavEpoch&)` (not yet queued nor counted: see deliver()), each
  /// rejected line is counted at once. Producer thread only; no lock is held
  /// while the callbacks run, so they may wait.
  template <class OnSample, class OnNav>
  void frame(std::string_view bytes, OnSample&& on_sample, OnNav&& on_nav);
  /// End of input: an unterminated last line is framed as well.
  template <class OnSample, class OnNav>
  void finish(OnSample&& on_sample, OnNav&& on_nav);

  enum class WhenFull : std::uint8_t {
    DropOldest,  ///< as a live link: the consumer that fell behind wants the present
    Wait,        ///< hold the producer until the consumer makes room
  };
  /// Stamps `s` with the host times now, counts it (lines_ok) and queues it.
  /// False, without queueing, when the stream has ended (e.g. close()).
  bool deliver(core::ImuSample s, WhenFull when_full);
  /// The same for a navigation epoch (stamped likewise), into the navigation queue (WhenFull::Wait
  /// waits for room in that queue).
  bool deliver(core::NavEpoch e, WhenFull when_full);
  /// Sleeps until `t` (steady clock) unless the stream ends first; false if
  /// it ended. Not a busy wait: a condition variable with a deadline.
  bool wait_until(std::chrono::steady_clock::time_point t);

  // ---- Both ----------------------------------------------------------------

  /// The stream is over; the first reason given is kept and reported by
  /// next() once the queue is empty. Wakes every waiter.
  void end(const std::string& reason);

  /// TerminalLink::next_imu: the oldest sample, nullopt after `timeout`
  /// without one, DeviceError(name, reason) once ended and drained, or
  /// DeviceError "link is not open" before the first open().
  std::optional<core::ImuSample> next(std::chrono::milliseconds timeout);
  /// TerminalLink::next_nav: the same over the navigation queue.
  std::optional<core::NavEpoch> next_nav(std::chrono::milliseconds timeout);
  /// Empties both queues.
  void discard();
  LinkCounters counters() const;

 private:
  // With `mu_` held.
  void enqueue_locked(const core::ImuSample& s);
  void enqueue_locked(const core::NavEpoch& e);
  template <class T>
  std::optional<T> next_from(std::deque<T>& q, std::chrono::milliseconds timeout);
  void count_rejection_locked(formats::ParseError e);
  void count_overlong();  // takes `mu_`
  void count_rejection(formats::ParseError e);

  const std::size_t max_line_;
  const std::size_t queue_capacity_;
  const formats::GpfpdStatusMap gpfpd_status_;

  // Producer thread only.
  formats::LineFramer framer_;
  std::uint64_t framer_overlong_seen_ = 0;

  // Shared with next() callers.
  mutable std::mutex mu_;
  std::condition_variable cv_;        ///< consumers: a sample or epoch arrived, or the stream ended
  std::condition_variable room_cv_;   ///< producers: room in a queue, or the stream ended
  std::string name_;
  std::deque<core::ImuSample> queue_;
  std::deque<core::NavEpoch> nav_queue_;
  LinkCounters counters_;
  bool opened_ = false;  ///< begin() was called at least once
  bool ended_ = false;   ///< the current connection / pass is over; `end_reason_` says why
  std::string end_reason_;
};

template <class OnSample, class OnNav>
void TerminalStream::frame(std::string_view bytes, OnSample&& on_sample, OnNav&& on_nav) {
  framer_.push(bytes, [&](std::string_view line) {
    count_overlong();  // keep the counts in stream order
    const ParsedLine p = parse_terminal_line(line, gpfpd_status_);
    switch (p.kind) {
      case ParsedLine::Kind::Imu: on_sample(static_cast<const core::ImuSample&>(p.imu)); break;
      case ParsedLine::Kind::Nav: on_nav(static_cast<const core::NavEpoch&>(p.nav)); break;
      case ParsedLine::Kind::Rejected: count_rejection(p.error); break;
    }
  });
  count_overlong();
}

template <class OnSample, class OnNav>
void TerminalStream::finish(OnSample&& on_sample, OnNav&& on_nav) {
  framer_.finish([&](std::string_view line) {
    const ParsedLine p = parse_terminal_line(line, gpfpd_status_);
    switch (p.kind) {
      case ParsedLine::Kind::Imu: on_sample(static_cast<const core::ImuSample&>(p.imu)); break;
      case ParsedLine::Kind::Nav: on_nav(static_cast<const core::NavEpoch&>(p.nav)); break;
      case ParsedLine::Kind::Rejected: count_rejection(p.error); break;
    }
  });
  count_overlong();
}

}  // namespace navcal::drivers::detail
