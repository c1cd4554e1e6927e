#pragma once
// What a procedure step gets: the station's drivers (through their interfaces),
// the raw-record recorder, and the job's progress and cancellation hooks. The
// context pulls every terminal sample through the recorder, so nothing a step
// reads escapes the technical record.
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::server::jobs {

/// The job was cancelled by a user (state "cancelled").
struct JobCancelled : std::runtime_error { JobCancelled() : std::runtime_error("cancelled by the user") {} };
/// The server is shutting down (state "interrupted"; the partial record is kept).
struct JobInterrupted : std::runtime_error { JobInterrupted() : std::runtime_error("interrupted: the server shut down during the job") {} };

/// Buffers samples and appends them to the record store in blocks.
class Recorder {
 public:
  Recorder(db::SampleStore& store, std::int64_t job_id, std::string stream, std::size_t block_size = 1000);
  ~Recorder();
  void add(const core::ImuSample& s);
  void flush();            ///< throws db::DbError
  std::int64_t count() const { return count_; }
  const std::string& stream() const { return stream_; }

 private:
  db::SampleStore& store_;
  std::int64_t job_id_;
  std::string stream_;
  std::size_t block_size_;
  std::vector<core::ImuSample> buffer_;
  std::int64_t count_ = 0;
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
  drivers::Turntable& table;
  drivers::TerminalLink& terminal;
  drivers::Fixture& fixture;
  Recorder& recorder;
  db::StepRepository& steps;
  std::function<void(double fraction, const std::string& message)> progress;
  /// Throws JobCancelled / JobInterrupted when the job must end.
  std::function<void()> check_continue;
  std::function<void(const LiveSample&)> live;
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

  /// Next terminal sample: recorded, shown live, cancellation checked.
  /// Throws DeviceError when the terminal is silent or its stream failed.
  core::ImuSample next_sample(const std::string& orientation);
};


}  // namespace navcal::server::jobs
