#include "navcal/server/jobs/procedure.hpp"

#include <cstdio>

#include "navcal/drivers/device_error.hpp"

namespace navcal::server::jobs {
namespace {

/// Why no sample came for `silence_ms`, from the link's counters at the start
/// (`before`) and at the end (`after`) of that wait: nothing at all arrived (the
/// terminal is off or its cable is out), bytes arrived but no line was framed (a
/// wrong baud rate), every line was rejected (said how many and for what), or
/// only navigation solutions came (the terminal's output is not its IMU).
std::string terminal_silence(const drivers::LinkCounters& before, const drivers::LinkCounters& after, int silence_ms) {
  char secs[32];
  std::snprintf(secs, sizeof secs, "%.1f s", silence_ms / 1000.0);
  const std::uint64_t bytes = after.bytes - before.bytes;
  const std::uint64_t rejected = after.lines_rejected - before.lines_rejected;
  const std::uint64_t nav = after.nav_lines_ok - before.nav_lines_ok;
  if (bytes == 0)
    return std::string("silent for ") + secs +
           " (no byte received): check the terminal's power, its output settings and the cable or network link";
  std::string msg = std::string("no valid IMU sample for ") + secs + " although " + std::to_string(bytes) + " bytes arrived";
  if (rejected > 0) {
    std::string why;
    const auto part = [&](std::uint64_t n, const char* what) {
      if (n == 0) return;
      why += (why.empty() ? "" : ", ") + std::to_string(n) + " " + what;
    };
    part(after.checksum_errors - before.checksum_errors, "with a bad or missing checksum");
    part(after.malformed - before.malformed, "malformed (wrong field count or values)");
    part(after.unknown_sentences - before.unknown_sentences, "of a sentence this link does not read");
    part(after.overlong - before.overlong, "longer than the line limit");
    msg += ": " + std::to_string(rejected) + (rejected == 1 ? " line" : " lines") + " rejected in that time (" + why + ")";
    if (nav > 0) msg += " and " + std::to_string(nav) + " navigation lines, no $GTIMU";
    return msg + "; check the terminal's baud rate, output format and cable";
  }
  if (nav > 0)
    return msg + ": " + std::to_string(nav) +
           " navigation lines ($GPFPD/#INSPVAXA) but no $GTIMU: set the terminal's output to its raw IMU ($GTIMU)";
  return msg + " but no line could be framed (no '$' or '#' start character): check the terminal's baud rate";
}

}  // namespace

namespace {
void append_block(db::SampleStore& store, std::int64_t job, const std::string& stream, const std::vector<core::ImuSample>& b) {
  store.append_imu(job, stream, b);
}
void append_block(db::SampleStore& store, std::int64_t job, const std::string& stream, const std::vector<core::NavEpoch>& b) {
  store.append_nav(job, stream, b);
}
}  // namespace

template <class T>
BlockRecorder<T>::BlockRecorder(db::SampleStore& store, std::int64_t job_id, std::string stream, std::size_t block_size)
    : store_(store), job_id_(job_id), stream_(std::move(stream)), block_size_(block_size) {
  buffer_.reserve(block_size_);
}

template <class T>
BlockRecorder<T>::~BlockRecorder() {
  // Last resort only: the runner flushes explicitly on every path and reports errors.
  try {
    flush();
  } catch (...) {
  }
}

template <class T>
void BlockRecorder<T>::add(const T& s) {
  buffer_.push_back(s);
  ++count_;
  if (buffer_.size() >= block_size_) flush();
}

template <class T>
void BlockRecorder<T>::flush() {
  if (buffer_.empty()) return;
  append_block(store_, job_id_, stream_, buffer_);
  buffer_.clear();
}

template class BlockRecorder<core::ImuSample>;
template class BlockRecorder<core::NavEpoch>;

void JobDevices::engage() {
  if (in_use_) return;
  if (station_.devices_in_use) station_.devices_in_use(true);
  in_use_ = true;
}

drivers::Turntable& JobDevices::table() {
  if (!table_) {
    if (!station_.make_turntable) throw std::logic_error("station " + station_.id + " has no turntable");
    engage();
    auto t = station_.make_turntable();
    t->connect();
    table_ = std::move(t);
  }
  return *table_;
}

drivers::TerminalLink& JobDevices::terminal() {
  if (!terminal_) {
    if (!station_.make_terminal) throw std::logic_error("station " + station_.id + " has no terminal link");
    engage();
    auto t = station_.make_terminal();
    t->open();
    terminal_ = std::move(t);
  }
  return *terminal_;
}

drivers::Fixture& JobDevices::fixture() {
  if (!station_.fixture) throw std::logic_error("station " + station_.id + " has no fixture");
  return *station_.fixture;
}

drivers::NavSimulator& JobDevices::simulator() {
  if (!simulator_) {
    if (!station_.make_simulator) throw std::logic_error("station " + station_.id + " has no simulator");
    engage();
    auto s = station_.make_simulator();
    s->connect();
    simulator_ = std::move(s);
  }
  return *simulator_;
}

drivers::TerminalControl& JobDevices::control() {
  if (!control_) {
    if (!station_.make_terminal_control)
      throw std::logic_error("station " + station_.id + " has no control link to the terminal");
    engage();
    auto c = station_.make_terminal_control();
    c->connect();
    control_ = std::move(c);
  }
  control_changed_ = true;
  return *control_;
}

drivers::EnvironmentSensor& JobDevices::environment() {
  if (!environment_) {
    if (!station_.make_environment_sensor) throw std::logic_error("station " + station_.id + " has no environment sensor");
    engage();
    environment_ = station_.make_environment_sensor();
  }
  return *environment_;
}

bool JobDevices::table_link_lost() const {
  return table_ && table_->link_state() == drivers::LinkState::LinkLost;
}

void JobDevices::release() noexcept {
  environment_.reset();
  if (simulator_) {
    simulator_->stop();  // scenario stopped, every signal off
    simulator_->close();
    simulator_.reset();
  }
  if (table_) {
    try {
      table_->stop_all();
    } catch (...) {
      // A lost link: the table's own watchdog brings every axis to rest.
    }
    table_.reset();
  }
  if (control_) {
    if (control_changed_) {
      try {
        control_->select_imu(drivers::ImuSource::Internal);
        control_->set_output(drivers::OutputFormat::Gtimu, station_.terminal_imu_rate_hz);
      } catch (...) {
        // The terminal keeps the simulator's settings until it is reset: the next job's terminal check says so.
      }
    }
    control_->close();
    control_.reset();
  }
  if (terminal_) {
    terminal_->close();
    terminal_.reset();
  }
  if (in_use_) {
    in_use_ = false;
    try {
      if (station_.devices_in_use) station_.devices_in_use(false);
    } catch (...) {
      // Pacing a virtual station's clock cannot fail in a way a job must hear of.
    }
  }
}

bool ProcedureContext::skip_done_step() {
  if (next_step_seq >= steps_done_before) return false;
  ++next_step_seq;
  return true;
}

core::ImuSample ProcedureContext::next_sample(const std::string& orientation) {
  check_continue();
  auto& link = terminal();
  auto s = link.next_imu(std::chrono::milliseconds(0));  // usually one is queued
  if (!s) {
    // The counters over exactly the silent wait say what the link received instead.
    const drivers::LinkCounters before = link.counters();
    s = link.next_imu(std::chrono::milliseconds(terminal_silence_ms));
    if (!s) throw drivers::DeviceError(link.name(), terminal_silence(before, link.counters(), terminal_silence_ms));
  }
  recorder.add(*s);
  if (watch_environment) watch_environment(s->device_time_ns, next_step_seq);
  if (live) {
    LiveSample l{*s, 0.0, orientation};
    try {
      l.table_rate_radps = table().status().axis(drivers::TableAxis::Inner).rate_radps;
    } catch (const drivers::DeviceError&) {
      // The step's own status check reports the link loss; the live view just shows 0.
    }
    live(l);
  }
  return *s;
}

}  // namespace navcal::server::jobs
