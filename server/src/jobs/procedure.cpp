#include "navcal/server/jobs/procedure.hpp"

#include "navcal/drivers/device_error.hpp"

namespace navcal::server::jobs {

Recorder::Recorder(db::SampleStore& store, std::int64_t job_id, std::string stream, std::size_t block_size)
    : store_(store), job_id_(job_id), stream_(std::move(stream)), block_size_(block_size) {
  buffer_.reserve(block_size_);
}

Recorder::~Recorder() {
  // Last resort only: the runner flushes explicitly on every path and reports errors.
  try {
    flush();
  } catch (...) {
  }
}

void Recorder::add(const core::ImuSample& s) {
  buffer_.push_back(s);
  ++count_;
  if (buffer_.size() >= block_size_) flush();
}

void Recorder::flush() {
  if (buffer_.empty()) return;
  store_.append_imu(job_id_, stream_, buffer_);
  buffer_.clear();
}

core::ImuSample ProcedureContext::next_sample(const std::string& orientation) {
  check_continue();
  auto s = terminal.next_imu(std::chrono::milliseconds(terminal_silence_ms));
  if (!s) {
    throw drivers::DeviceError(terminal.name(), "no data for " + std::to_string(terminal_silence_ms / 1000.0).substr(0, 3) +
                                                    " s: check the terminal's power and output link");
  }
  recorder.add(*s);
  if (live) {
    LiveSample l{*s, 0.0, orientation};
    try {
      l.table_rate_radps = table.status().axis(drivers::TableAxis::Inner).rate_radps;
    } catch (const drivers::DeviceError&) {
      // The step's own status check reports the link loss; the live view just shows 0.
    }
    live(l);
  }
  return *s;
}

}  // namespace navcal::server::jobs
