#pragma once
// The terminal under test's output stream, as procedures see it: framed and
// parsed samples with the terminal's own time tags, pulled with a timeout.
// A terminal outputs raw IMU data ($GTIMU) or navigation solutions ($GPFPD,
// NovAtel #INSPVAXA), or both interleaved: each kind has its own queue.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"

namespace navcal::drivers {

struct LinkCounters {
  std::uint64_t bytes = 0;
  std::uint64_t lines_ok = 0;         ///< good lines of every kind ($GTIMU, $GPFPD, #INSPVAXA)
  std::uint64_t nav_lines_ok = 0;     ///< of lines_ok: the navigation solutions ($GPFPD, #INSPVAXA)
  std::uint64_t lines_rejected = 0;   ///< all rejections (sum of the below)
  std::uint64_t checksum_errors = 0;
  std::uint64_t malformed = 0;        ///< wrong field count, non-numeric, out of range
  std::uint64_t overlong = 0;         ///< exceeded the framer's length cap
  std::uint64_t unknown_sentences = 0;  ///< well-formed but not a sentence this link parses
  std::uint64_t dropped_queue_full = 0;      ///< good lines dropped, either queue full
  std::uint64_t nav_dropped_queue_full = 0;  ///< of dropped_queue_full: navigation epochs
};

class TerminalLink {
 public:
  virtual ~TerminalLink() = default;
  virtual std::string name() const = 0;
  /// Open the stream and start reading. Throws DeviceError when it cannot.
  virtual void open() = 0;
  virtual void close() noexcept = 0;
  /// Next IMU sample in arrival order, or nullopt after `timeout` without one.
  /// Throws DeviceError when the stream ended or failed (after the queue drains).
  virtual std::optional<core::ImuSample> next_imu(std::chrono::milliseconds timeout) = 0;
  /// Next navigation epoch ($GPFPD or #INSPVAXA; NavEpoch::solution from the
  /// status) in arrival order, or nullopt after `timeout` without one. Throws
  /// DeviceError when the stream ended or failed (after this queue drains).
  virtual std::optional<core::NavEpoch> next_nav(std::chrono::milliseconds timeout) = 0;
  /// Drop everything queued so far, samples and epochs (e.g. from before a step began).
  virtual void discard_pending() = 0;
  virtual LinkCounters counters() const = 0;
};

}  // namespace navcal::drivers
