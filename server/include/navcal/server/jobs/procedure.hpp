#pragma once
// What a procedure step gets: the station's drivers (through their interfaces),
// the raw-record recorder, and the job's progress and cancellation hooks. The
// context pulls every terminal sample through the recorder, so nothing a step
// reads escapes the technical record.
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/nav_simulator.hpp"
#include "navcal/drivers/terminal_control.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::server::jobs {

/// The job was cancelled by a user (state "cancelled").
struct JobCancelled : std::runtime_error { JobCancelled() : std::runtime_error("cancelled by the user") {} };
/// The server is shutting down (state "interrupted"; the partial record is kept).
struct JobInterrupted : std::runtime_error { JobInterrupted() : std::runtime_error("interrupted: the server shut down during the job") {} };

/// Buffers samples (core::ImuSample) or epochs (core::NavEpoch) of one stream
/// and appends them to the record store in blocks.
template <class T>
class BlockRecorder {
 public:
  BlockRecorder(db::SampleStore& store, std::int64_t job_id, std::string stream, std::size_t block_size = 1000);
  ~BlockRecorder();
  void add(const T& s);
  void flush();            ///< throws db::DbError
  std::int64_t count() const { return count_; }
  const std::string& stream() const { return stream_; }

 private:
  db::SampleStore& store_;
  std::int64_t job_id_;
  std::string stream_;
  std::size_t block_size_;
  std::vector<T> buffer_;
  std::int64_t count_ = 0;
};
using Recorder = BlockRecorder<core::ImuSample>;
using NavRecorder = BlockRecorder<core::NavEpoch>;
extern template class BlockRecorder<core::ImuSample>;
extern template class BlockRecorder<core::NavEpoch>;

/// The devices of a station that a job has connected so far. Each is connected
/// on first use, so a job connects only what its items need; release() (and
/// the destructor) leaves each one safe: the table stopped, the scenario stopped
/// and the RF off, the terminal's own IMU and raw output restored.
class JobDevices {
 public:
  explicit JobDevices(const Station& station) : station_(station) {}
  ~JobDevices() { release(); }
  JobDevices(const JobDevices&) = delete;
  JobDevices& operator=(const JobDevices&) = delete;

  drivers::Turntable& table();            ///< throws DeviceError (or std::logic_error: the station has none)
  drivers::TerminalLink& terminal();
  drivers::Fixture& fixture();
  drivers::NavSimulator& simulator();
  drivers::TerminalControl& control();
  drivers::EnvironmentSensor& environment();  ///< throws DeviceError (or std::logic_error: none)
  /// Whether the table was connected and its link is now lost.
  bool table_link_lost() const;
  void release() noexcept;

 private:
  const Station& station_;
  std::unique_ptr<drivers::Turntable> table_;
  std::unique_ptr<drivers::TerminalLink> terminal_;
  std::unique_ptr<drivers::NavSimulator> simulator_;
  std::unique_ptr<drivers::TerminalControl> control_;
  std::unique_ptr<drivers::EnvironmentSensor> environment_;
  bool control_changed_ = false;  ///< the job switched the terminal's IMU or output: restore them
  bool in_use_ = false;           ///< Station::devices_in_use(true) was called, and not yet (false)
  void engage();
};

/// A question put to a person; the job waits in `awaiting_operator` for the answer.
struct Prompt {
  std::string id;                    ///< unique within the job, e.g. "appearance.case"
  std::string text;
  std::vector<std::string> choices;  ///< the allowed answers, e.g. {"pass", "fail"}
};
struct PromptAnswer {
  std::string answer, remark, by;
};

/// A live view of one sample for the UI (decimated by the caller).
struct LiveSample {
  core::ImuSample sample;
  double table_rate_radps = 0;
  std::string orientation;
};

struct ProcedureContext {
  std::int64_t job_id = 0;
  const Station& station;
  JobDevices& devices;
  Recorder& recorder;  ///< terminal.imu
  db::StepRepository& steps;
  db::SampleStore& store;  ///< for the other streams of the record
  std::function<void(double fraction, const std::string& message)> progress;
  /// Throws JobCancelled / JobInterrupted when the job must end.
  std::function<void()> check_continue;
  std::function<void(const LiveSample&)> live;
  /// Puts a prompt to a person and waits for the answer (recorded on the
  /// `operator` stream); a prompt answered before a resume is not asked again.
  /// Throws JobCancelled / JobInterrupted while waiting.
  std::function<PromptAnswer(const Prompt&)> ask;
  /// Waits in `awaiting_operator`, saying `what` the operator must do, until
  /// `ready()` holds (checked whenever the job is woken, and four times a
  /// second). Returns at once when it holds already. Throws JobCancelled /
  /// JobInterrupted while waiting.
  std::function<void(const std::string& what, const std::function<bool()>& ready)> await_operator;
  /// Reads the environment before `what` (an item, a step, a run) and records it on the
  /// `environment` stream; outside the station's limits the job holds
  /// (awaiting_operator) until it is back within them, and the hold is
  /// recorded as a deviation. Throws JobCancelled / JobInterrupted while holding.
  std::function<void(const std::string& what)> check_environment;
  /// Watches the environment while a step is under way, by the device time `t` of
  /// what arrives: a reading once per minute of device time, on the
  /// `environment` stream when it changed; one outside the limits is recorded
  /// as an excursion and a deviation naming the step (`step_seq`). It never
  /// holds: a step in progress is not cut; the hold comes before the next.
  std::function<void(core::GpsTimeNs t, int step_seq)> watch_environment;
  /// How long the terminal may stay silent (wall clock: a liveness check, never a duration).
  int terminal_silence_ms = 3000;
  /// The seq of the next step tagged on the record (unique within the job).
  int next_step_seq = 0;
  /// Steps the job completed before it was interrupted: a resumed job's plan is
  /// the same, so its phases skip the first `steps_done_before` steps.
  int steps_done_before = 0;
  /// Whether the next step of the plan was recorded before the interruption;
  /// if so it is counted as done and the phase records nothing.
  bool skip_done_step();

  drivers::Turntable& table() { return devices.table(); }
  drivers::TerminalLink& terminal() { return devices.terminal(); }
  drivers::Fixture& fixture() { return devices.fixture(); }

  /// Next terminal sample: recorded, shown live, cancellation checked.
  /// Throws DeviceError when the terminal is silent or its stream failed.
  core::ImuSample next_sample(const std::string& orientation);
};


}  // namespace navcal::server::jobs
