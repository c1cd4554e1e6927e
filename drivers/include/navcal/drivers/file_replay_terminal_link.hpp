#pragma once
// A recorded terminal output file played back as if the terminal were
// connected: the same framing and parsing ($GTIMU samples, $GPFPD / #INSPVAXA
// navigation epochs) as the live links, delivered at the pace of their own
// time tags (or as fast as they are taken).
// Lets procedures and their tests run on a recording without the hardware.
#include <cstdint>
#include <memory>
#include <string>

#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/terminal_link.hpp"

namespace navcal::drivers {

struct FileReplayTerminalLinkConfig {
  std::string path;     ///< the recorded file (the terminal's raw output: $GTIMU, $GPFPD, #INSPVAXA lines)
  /// Playback rate relative to the recording: 1 = recorded pace, 2 = twice as
  /// fast, 0 = no pacing (as fast as the consumer takes them).
  double speed = 1.0;
  /// A time-tag step backwards, or forwards by more than this [ms], is not
  /// waited for: the replay resumes pacing from that sample (a recording that
  /// was paused, or a GPS week becoming known after week-0 samples).
  std::int64_t max_gap_ms = 5000;
  std::size_t max_line = 512;
  std::size_t queue_capacity = 1'000'000;  ///< samples held (see the class comment)
  /// Reads the $GPFPD status byte into NavEpoch::solution (see GpfpdStatusMap).
  formats::GpfpdStatusMap gpfpd_status = formats::GpfpdStatusMap::defaults();
};

/// name() is "terminal replay <path>". open() opens the file and starts the
/// replay from its beginning; a sample or epoch is due at
///   t_open + (device_time − device_time_of_first_line) / speed
/// (host steady clock; re-anchored after a gap, see max_gap_ms; samples and
/// epochs share this one timeline, in file order) and a sample carries the
/// host steady/system times of its delivery. Paced, a full queue drops its
/// oldest entry as a live link does (counted); with speed 0 the replay
/// instead waits for the consumer, so nothing of the file is lost — which
/// means a consumer of a mixed file must take both kinds, or the replay stalls
/// once the untaken queue holds queue_capacity entries. Damaged lines are
/// counted as they are reached. At end of file, once a queue has drained,
/// next_imu / next_nav throw DeviceError "replay ended …", as a dropped
/// connection does; open() again replays the file anew.
class FileReplayTerminalLink final : public TerminalLink {
 public:
  explicit FileReplayTerminalLink(FileReplayTerminalLinkConfig cfg);
  ~FileReplayTerminalLink() override;
  std::string name() const override;
  /// DeviceError when the file cannot be opened or the speed is not a finite
  /// number ≥ 0.
  void open() override;
  void close() noexcept override;
  std::optional<core::ImuSample> next_imu(std::chrono::milliseconds timeout) override;
  std::optional<core::NavEpoch> next_nav(std::chrono::milliseconds timeout) override;
  void discard_pending() override;
  LinkCounters counters() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
