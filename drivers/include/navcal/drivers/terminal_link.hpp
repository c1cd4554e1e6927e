#pragma once
// The terminal under test's output stream, as procedures see it: framed and
// parsed samples with the terminal's own time tags, pulled with a timeout.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "navcal/core/imu_sample.hpp"

namespace navcal::drivers {

struct LinkCounters {
  std::uint64_t bytes = 0;
  std::uint64_t lines_ok = 0;
  std::uint64_t lines_rejected = 0;   ///< all rejections (sum of the below)
  std::uint64_t checksum_errors = 0;
  std::uint64_t malformed = 0;        ///< wrong field count, non-numeric, out of range
  std::uint64_t overlong = 0;         ///< exceeded the framer's length cap
  std::uint64_t unknown_sentences = 0;  ///< well-formed but not a sentence this link parses
  std::uint64_t dropped_queue_full = 0;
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
  /// Drop everything queued so far (e.g. samples from before a step began).
  virtual void discard_pending() = 0;
  virtual LinkCounters counters() const = 0;
};

}  // namespace navcal::drivers
