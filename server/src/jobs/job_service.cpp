#include "navcal/server/jobs/job_service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <ctime>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/record_reader.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/server/jobs/refusal.hpp"
#include "navcal/server/jobs/analysis.hpp"
#include "navcal/server/jobs/phases.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/job_state.hpp"
#include "navcal/server/jobs/procedure.hpp"
#include "navcal/server/jobs/procedures.hpp"
#include "navcal/server/jobs/record_export.hpp"
#include "navcal/server/jobs/registers.hpp"
#include "navcal/server/jobs/road.hpp"
#include "navcal/server/jobs/pagination.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/core/uncertainty.hpp"

namespace navcal::server::jobs {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

json iso_time_or_null(std::int64_t unix_ms) {
  if (unix_ms <= 0) return nullptr;
  const std::time_t t = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[40];
  std::snprintf(out, sizeof out, "%s.%03dZ", buf, static_cast<int>(unix_ms % 1000));
  return std::string(out);
}

json job_json(const db::JobRow& j) {
  json req = json::parse(j.request_json, nullptr, false);
  if (req.is_discarded()) req = json::object();
  json deviations = req.value("deviations", json::array());
  return {{"id", j.id},
          {"station", j.station},
          {"state", j.state},
          {"progress", j.progress},
          {"message", j.message},
          {"kind", req.value("kind", json(nullptr))},
          {"customer", req.value("customer", json(nullptr))},
          {"terminal", req.value("terminal", json(nullptr))},
          {"items", req.value("items", json::array())},
          {"params", req.value("params", json::object())},
          {"created_by", j.created_by},
          {"created_at", iso_time_or_null(j.created_at_ms)},
          {"started_at", iso_time_or_null(j.started_at_ms)},
          {"finished_at", iso_time_or_null(j.finished_at_ms)},
          {"priority", j.priority},
          {"revision", j.revision},
          {"deviations", deviations}};
}

std::string format_fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", std::max(0, decimals), v);
  return buf;
}

json result_json(const db::ResultRow& r) {
  json j = {{"item", r.item}, {"axis", r.axis}, {"quantity", r.quantity}, {"value", r.value}, {"unit", r.unit},
            {"U", std::isfinite(r.U) ? json(r.U) : json(nullptr)}, {"k", r.k},
            {"estimator_version", r.estimator_version}, {"record_hash", r.record_hash}};
  if (std::isfinite(r.U) && r.U > 0 && std::isfinite(r.value)) {
    const auto rr = core::round_for_report(r.value, r.U);
    j["reported"] = {{"value", format_fixed(rr.value, rr.decimals)}, {"U", format_fixed(rr.U, rr.decimals)}};
  }
  if (r.run > 0) j["run"] = r.run;
  if (std::isfinite(r.after_s)) j["after_s"] = r.after_s;
  json budget = json::parse(r.budget_json.empty() ? "null" : r.budget_json, nullptr, false);
  if (!budget.is_discarded() && !budget.is_null()) j["budget"] = budget;
  return j;
}

/// The device time an item takes by its parameters [s]: for progress and the ETA.
double planned_item_s(Item item, const JobRequest& req) { return procedure_of(item).planned_s(req); }

/// What the runner knows of the job it holds, for the plan and the ETA.
struct LiveJob {
  std::vector<Item> order;
  std::size_t item_index = 0;  ///< the item running now (order.size() once acquisition ended)
  double total_s = 0;          ///< planned device time of the whole job
  double fraction = 0;         ///< of the planned device time done
  double active_wall_s = 0;    ///< wall time spent running (not waiting for the operator)
  bool waiting = false;        ///< awaiting the operator: no ETA
  std::chrono::steady_clock::time_point active_since{};
  std::int64_t eta_unix_ms = 0;  ///< 0: none yet
};

std::int64_t unix_ms_now() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// {"items": [{"item", "planned_s", "state": done|running|pending|not_run}], "planned_s", "eta"}:
/// the job's items in the order its station runs them, with their device time.
json plan_json(const db::JobRow& j, const LiveJob* live) {
  json out = {{"items", json::array()}, {"planned_s", 0.0}, {"eta", nullptr}};
  JobRequest req;
  try {
    req = stored_job_request(j.request_json, {1e9});
  } catch (const std::exception&) {
    return out;  // a request this version cannot read back: no plan
  }
  const auto order = run_order(req);
  double total = 0;
  for (std::size_t i = 0; i < order.size(); ++i) {
    const double s = planned_item_s(order[i], req);
    total += s;
    std::string state = "pending";
    if (live) state = i < live->item_index ? "done" : i == live->item_index ? "running" : "pending";
    else if (j.state == "done" || j.state == "analysing") state = "done";
    else if (j.state == "failed" || j.state == "cancelled") state = "not_run";
    out["items"].push_back({{"item", std::string(to_string(order[i]))}, {"planned_s", s}, {"state", state}});
  }
  out["planned_s"] = total;
  // Only while it runs: the row may already say done while its runner still holds it.
  if (live && live->eta_unix_ms > 0 && !live->waiting && j.state == "running") out["eta"] = iso_time_or_null(live->eta_unix_ms);
  return out;
}

}  // namespace

struct JobService::Impl {
  struct StationRuntime {
    std::shared_ptr<Station> station;
    std::thread runner;
    std::int64_t current_job = 0;
    std::atomic<bool> cancel_current{false};
    LiveJob live;  ///< of current_job, under Impl::m
  };

  std::shared_ptr<db::Database> db;
  EventBus& events;
  db::JobRepository jobs;
  db::StepRepository steps;
  db::SampleStore samples;
  db::ResultRepository results;
  db::AuditLog audit;
  db::PromptRepository prompts;
  Registers registers;

  mutable std::mutex m;
  std::condition_variable cv;
  std::condition_variable prompt_cv;  ///< an answer (or an upload) arrived
  std::mutex upload_m;               ///< one road-log upload at a time
  std::map<std::string, std::unique_ptr<StationRuntime>> stations;
  std::atomic<bool> stopping{false};

  /// The digests of the records last asked for (GET /jobs/{id}/streams), by
  /// job, each with the record's extent when it was taken: hashing a first
  /// calibration's record reads every payload, and a LIMS may poll.
  struct CachedDigest {
    db::SampleStore::RecordExtent extent;
    db::SampleStore::RecordDigest digest;
  };
  static constexpr std::size_t kDigestCacheJobs = 32;
  std::mutex digest_m;
  std::map<std::int64_t, CachedDigest> digests;
  std::deque<std::int64_t> digest_order;  ///< oldest first

  db::SampleStore::RecordDigest digest_of(std::int64_t id) {
    // The extent first: blocks appended while hashing make the next extent differ.
    const auto extent = samples.extent(id);
    {
      std::lock_guard lk(digest_m);
      if (auto it = digests.find(id); it != digests.end() && it->second.extent == extent) return it->second.digest;
    }
    auto digest = samples.digest(id);
    std::lock_guard lk(digest_m);
    if (digests.find(id) == digests.end()) {
      digest_order.push_back(id);
      if (digest_order.size() > kDigestCacheJobs) {
        digests.erase(digest_order.front());
        digest_order.pop_front();
      }
    }
    digests[id] = {extent, digest};
    return digest;
  }

  Impl(std::shared_ptr<db::Database> d, EventBus& e)
      : db(d), events(e), jobs(d), steps(d), samples(d), results(d), audit(d), prompts(d),
        registers(
            d, [this](const std::string& a, const std::string& act, const std::string& det) { record(a, act, det); },
            [this](const std::string& id) {
              std::lock_guard lk(m);
              return stations.count(id) > 0;
            }) {}

  /// Each action is audited once, here. The action has happened by now: a failed
  /// audit write must not fail the request (a client would retry and create the
  /// job twice), so it is logged loudly instead.
  void record(const std::string& actor, const std::string& action, const std::string& detail) noexcept {
    try {
      audit.append(actor, action, detail);
    } catch (const std::exception& e) {
      spdlog::error("audit log: could not record {} by {} ({}): {}", action, actor, detail, e.what());
    }
  }

  /// "44651 samples" or "12000 samples, 3100 epochs, 12 events": what the record holds.
  std::string record_summary(std::int64_t id) const noexcept {
    try {
      std::int64_t imu = 0, nav = 0, ev = 0;
      for (const auto& s : samples.streams(id)) {
        switch (s.kind) {
          case db::SampleStore::StreamKind::Imu: imu += s.count; break;
          case db::SampleStore::StreamKind::Nav: nav += s.count; break;
          case db::SampleStore::StreamKind::Events: ev += s.count; break;
        }
      }
      std::string out = std::to_string(imu) + " samples";
      if (nav) out += ", " + std::to_string(nav) + " navigation epochs";
      if (ev) out += ", " + std::to_string(ev) + (ev == 1 ? " event" : " events");
      return out;
    } catch (const std::exception& e) {
      return std::string("a record that cannot be read (") + e.what() + ")";
    }
  }

  /// The job as the API shows it: its row, and its plan (with the ETA while a station runs it).
  json job_view(const db::JobRow& row) const {
    json out = job_json(row);
    std::optional<LiveJob> live;
    {
      std::lock_guard lk(m);
      if (auto it = stations.find(row.station); it != stations.end() && it->second->current_job == row.id) live = it->second->live;
    }
    out["plan"] = plan_json(row, live ? &*live : nullptr);
    return out;
  }

  void publish_job(std::int64_t id) {
    if (auto j = jobs.get(id)) events.publish(json{{"type", "job.updated"}, {"job", job_view(*j)}}.dump());
  }

  /// Updates the runner's view of its job under the lock (`f` gets the LiveJob).
  template <class F>
  void update_live(StationRuntime& rt, F f) {
    std::lock_guard lk(m);
    f(rt.live);
  }

  json station_json(const StationRuntime& rt) const {
    const Station& s = *rt.station;
    json devices = json::array();
    for (const auto& d : s.devices) devices.push_back({{"kind", d.kind}, {"protocol", d.protocol}, {"endpoint", d.endpoint}});
    const int queued = jobs.queued_count(s.id);
    json out = {{"id", s.id},
                {"name", s.name},
                {"kind", s.kind},
                {"state", rt.current_job ? "busy" : "idle"},
                {"current_job", rt.current_job ? json(rt.current_job) : json(nullptr)},
                {"queue_length", queued},
                {"latitude_deg", core::rad_to_deg(s.latitude_rad)},
                {"height_m", s.height_m},
                {"devices", devices}};
    const std::string today = utc_date_today();
    try {
      out["standards"] = registers.standards_of(s.id, today);
      json blocked = json::array();
      for (const auto& o : registers.overdue(s.id, today)) blocked.push_back(o.name + " " + o.identity + " (due " + o.due + ")");
      out["blocked_by"] = blocked;
      if (!blocked.empty()) out["state"] = "blocked";
    } catch (const std::exception& e) {
      spdlog::error("station {}: cannot read its standards: {}", s.id, e.what());
    }
    if (!s.validation_truth_json.empty()) {
      json truth = json::parse(s.validation_truth_json, nullptr, false);
      if (!truth.is_discarded()) out["validation_truth"] = truth;
    }
    return out;
  }

  void publish_station(const StationRuntime& rt) {
    json s;
    {
      std::lock_guard lk(m);
      s = station_json(rt);
    }
    events.publish(json{{"type", "station.updated"}, {"station", s}}.dump());
  }

  void runner_loop(StationRuntime& rt) {
    while (!stopping) {
      std::optional<db::JobRow> job;
      try {
        // A station whose standards are past due starts nothing; its next job says why.
        const auto overdue = registers.overdue(rt.station->id, utc_date_today());
        if (!overdue.empty()) {
          std::string why = "waiting: station " + rt.station->id + " has standards past due:";
          for (const auto& o : overdue) why += " " + o.name + " " + o.identity + " (certificate " + o.certificate + ", due " + o.due + ");";
          why.back() = '.';
          if (auto next = jobs.next_queued(rt.station->id); next && next->message != why) {
            jobs.set_progress(next->id, 0.0, why);
            publish_job(next->id);
          }
          std::unique_lock lk(m);
          cv.wait_for(lk, std::chrono::milliseconds(500), [&] { return stopping.load(); });
          continue;
        }
        // Taken and marked running in one statement: a cancel either beat it or finds it running.
        job = jobs.claim_next(rt.station->id, "connecting to the station's devices");
      } catch (const std::exception& e) {
        spdlog::error("station {}: cannot read the queue: {}", rt.station->id, e.what());
      }
      if (!job) {
        std::unique_lock lk(m);
        cv.wait_for(lk, std::chrono::milliseconds(500), [&] { return stopping.load(); });
        continue;
      }
      {
        std::lock_guard lk(m);
        rt.current_job = job->id;
        rt.cancel_current = false;
      }
      publish_station(rt);
      try {
        run_job(rt, *job);
      } catch (const std::exception& e) {
        // Only the bookkeeping around a job can get here (the procedure's own failures are caught inside).
        spdlog::error("station {}: job {}: {}", rt.station->id, job->id, e.what());
        try {
          jobs.transition(job->id, "running", "failed", std::string("internal error: ") + e.what());
          publish_job(job->id);
        } catch (...) {
        }
      }
      {
        std::lock_guard lk(m);
        rt.current_job = 0;
      }
      publish_station(rt);
    }
  }

  void run_job(StationRuntime& rt, const db::JobRow& job) {
    const Station& st = *rt.station;
    JobRequest req = stored_job_request(job.request_json, {core::radps_to_dps(st.inner_rate_limit_radps)});

    publish_job(job.id);
    spdlog::info("job {} on {}: started", job.id, st.id);

    // Progress events are throttled on the wall clock: the UI needs a few per second.
    auto last_publish = Clock::now() - std::chrono::seconds(1);
    auto last_live = last_publish;
    std::string last_message;
    auto progress = [&](double f, const std::string& msg) {
      const auto now = Clock::now();
      // The ETA: the rest of the planned device time at the pace device time has gone so far.
      update_live(rt, [&](LiveJob& l) {
        l.fraction = std::clamp(f, 0.0, 1.0);
        const double active = l.active_wall_s + (l.waiting ? 0.0 : std::chrono::duration<double>(now - l.active_since).count());
        const double done_s = l.fraction * l.total_s;
        if (active >= 2.0 && done_s > 0) l.eta_unix_ms = unix_ms_now() + static_cast<std::int64_t>((l.total_s - done_s) / (done_s / active) * 1000.0);
      });
      if (msg == last_message && now - last_publish < std::chrono::milliseconds(250)) return;
      last_message = msg;
      last_publish = now;
      jobs.set_progress(job.id, std::clamp(f, 0.0, 1.0), msg);
      publish_job(job.id);
    };
    auto live = [&](const LiveSample& l) {
      const auto now = Clock::now();
      if (now - last_live < std::chrono::milliseconds(100)) return;
      last_live = now;
      json g = json::array();
      for (int i = 0; i < 3; ++i) g.push_back(core::radps_to_dps(l.sample.gyro_radps[i]));
      events.publish(json{{"type", "sample"}, {"station", st.id}, {"job_id", job.id}, {"t_ns", l.sample.device_time_ns},
                          {"gyro_dps", g}, {"table_rate_dps", core::radps_to_dps(l.table_rate_radps)},
                          {"orientation", l.orientation}}.dump());
    };
    auto check_continue = [&] {
      if (stopping) throw JobInterrupted();
      if (rt.cancel_current) throw JobCancelled();
    };

    Recorder recorder(samples, job.id, "terminal.imu");
    std::string final_state = "failed", final_message;
    std::string current = "running";  // the state the runner holds the job in
    // Time spent waiting for the operator does not count towards the ETA's pace.
    auto set_waiting = [&](bool w) {
      update_live(rt, [&](LiveJob& l) {
        const auto now = Clock::now();
        if (w && !l.waiting) l.active_wall_s += std::chrono::duration<double>(now - l.active_since).count();
        if (!w && l.waiting) l.active_since = now;
        l.waiting = w;
      });
    };
    // The job waits for a person (a prompt, an upload, the environment) and goes on.
    auto enter_wait = [&](const std::string& message) {
      if (!jobs.transition(job.id, current, "awaiting_operator", message))
        throw std::runtime_error("the job left '" + current + "' while its station held it");
      current = "awaiting_operator";
      set_waiting(true);
    };
    auto leave_wait = [&](const std::string& message) {
      if (!jobs.transition(job.id, "awaiting_operator", "running", message))
        throw std::runtime_error("the job left 'awaiting_operator' while its station held it");
      current = "running";
      set_waiting(false);
    };
    // Outlives the procedures so that a failure can say whether the station could
    // still command the table; every device it connected is left safe on every path.
    JobDevices devices(st);
    // The operator's prompts: asked, waited for (awaiting_operator), answered.
    auto record_event = [&](const std::string& stream, const json& e) {
      const db::SampleStore::Event ev{gps_time_now_ns(), e.dump()};
      samples.append_events(job.id, stream, std::span(&ev, 1));
    };
    auto ask = [&](const Prompt& p) -> PromptAnswer {
      if (auto row = prompts.get(job.id, p.id); row && row->answered) return {row->answer, row->remark, row->answered_by};
      // The job waits before the prompt is visible: whoever sees an open prompt sees the job awaiting its answer.
      enter_wait("waiting for the operator: " + p.text);
      db::PromptRow asked;
      asked.job_id = job.id;
      asked.id = p.id;
      asked.text = p.text;
      asked.choices_json = json(p.choices).dump();
      prompts.ask(asked);
      record_event("operator", {{"kind", "prompt"}, {"id", p.id}, {"text", p.text}, {"choices", p.choices}});
      publish_job(job.id);
      events.publish(json{{"type", "prompt"}, {"station", st.id}, {"job_id", job.id},
                          {"prompt", {{"id", p.id}, {"text", p.text}, {"choices", p.choices}, {"answered", false}}}}
                         .dump());
      std::optional<db::PromptRow> row;
      for (;;) {
        check_continue();
        row = prompts.get(job.id, p.id);
        if (row && row->answered) break;
        std::unique_lock lk(m);
        prompt_cv.wait_for(lk, std::chrono::milliseconds(250));
      }
      record_event("operator", {{"kind", "answer"}, {"id", p.id}, {"answer", row->answer}, {"remark", row->remark},
                                {"by", row->answered_by}});
      leave_wait("answered by " + row->answered_by + ": " + p.text);
      publish_job(job.id);
      return {row->answer, row->remark, row->answered_by};
    };
    // Waits for what an operator does outside the job (the road logs' uploads).
    auto await_operator = [&](const std::string& what, const std::function<bool()>& ready) {
      if (ready()) return;
      enter_wait("waiting for the operator: " + what);
      publish_job(job.id);
      for (;;) {
        check_continue();
        if (ready()) break;
        std::unique_lock lk(m);
        prompt_cv.wait_for(lk, std::chrono::milliseconds(250));
      }
      leave_wait("done by the operator: " + what);
      publish_job(job.id);
    };
    // The environment (§6.1), read before each item, table step and simulator
    // run (check_environment: outside the station's limits the job holds until
    // it is back within them) and watched while a step is under way
    // (watch_environment: an excursion is recorded, the hold comes before the next step).
    const EnvironmentLimits& lim = st.environment_limits;
    const auto reading_text = [](const drivers::EnvironmentReading& r) {
      char b[96];
      std::snprintf(b, sizeof b, "%.1f °C, %.1f %% RH", r.temperature_c, r.humidity_pct);
      return std::string(b);
    };
    const std::string limits_text = [&] {
      char b[128];
      std::snprintf(b, sizeof b, "%g °C … %g °C, %g %% … %g %% RH", lim.temperature_min_c, lim.temperature_max_c,
                    lim.humidity_min_pct, lim.humidity_max_pct);
      return std::string(b);
    }();
    bool sensor_failed = false;
    if (samples.count(job.id, "environment") == 0) {
      if (req.environment)
        record_event("environment", {{"kind", "entered"}, {"by", job.created_by}, {"temperature_c", req.environment->temperature_c},
                                     {"humidity_pct", req.environment->humidity_pct}});
      else if (!st.make_environment_sensor && has_table_item(req))
        jobs.add_deviation(job.id, "environment: neither measured nor entered (§6.1: " + limits_text + ")");
    }
    using Reading = std::pair<drivers::EnvironmentReading, std::string>;  // the reading and its source
    auto read_environment = [&]() -> std::optional<Reading> {
      if (st.make_environment_sensor && !sensor_failed) {
        try {
          auto& s = devices.environment();
          return Reading{s.read(), s.name()};
        } catch (const drivers::DeviceError& e) {
          // A failed sensor does not end a calibration: it is recorded, and the entered readings (if any) count.
          sensor_failed = true;
          record_event("environment", {{"kind", "sensor_error"}, {"error", e.what()}});
          jobs.add_deviation(job.id, std::string("environment: the sensor failed (") + e.what() + "); not measured from then on");
          publish_job(job.id);
        }
      }
      std::optional<Reading> entered;
      for (const auto& e : samples.read_events(job.id, "environment")) {
        const json j = json::parse(e.json, nullptr, false);
        if (j.is_object() && j.value("kind", "") == "entered")
          entered = Reading{{j["temperature_c"].get<double>(), j["humidity_pct"].get<double>()}, "entered by " + j.value("by", "")};
      }
      return entered;
    };
    // Readings go on the stream when they change, and at least every 10 min
    // (server time) while they do not: the record shows the environment
    // throughout without a copy of the same reading before every step.
    std::optional<Reading> last_recorded;
    core::GpsTimeNs last_recorded_at = 0;
    auto record_reading = [&](const Reading& r, const char* when, const std::string& what) {
      const core::GpsTimeNs now = gps_time_now_ns();
      if (last_recorded && last_recorded->first.temperature_c == r.first.temperature_c &&
          last_recorded->first.humidity_pct == r.first.humidity_pct && last_recorded->second == r.second &&
          now - last_recorded_at < 600 * core::kNsPerSecond)
        return;
      record_event("environment", {{"kind", "reading"}, {"source", r.second}, {"temperature_c", r.first.temperature_c},
                                   {"humidity_pct", r.first.humidity_pct}, {when, what}});
      last_recorded = r;
      last_recorded_at = now;
    };
    auto check_environment = [&](const std::string& what) {
      auto r = read_environment();
      if (!r) return;
      record_reading(*r, "before", what);
      if (lim.admits(r->first)) return;
      const std::string why = reading_text(r->first) + " is outside " + limits_text + " (§6.1)";
      const auto t0 = gps_time_now_ns();
      const auto w0 = Clock::now();
      enter_wait("holding before " + what + ": " + why + "; it continues once the environment is back within" +
                               (st.make_environment_sensor ? "" : " (enter a reading: POST /api/v1/jobs/" + std::to_string(job.id) + "/environment)"));
      publish_job(job.id);
      for (;;) {
        check_continue();
        {
          std::unique_lock lk(m);
          prompt_cv.wait_for(lk, std::chrono::seconds(1));
        }
        check_continue();
        auto now = read_environment();
        if (!now) break;  // the sensor failed and nothing was entered: recorded as a deviation already
        if (now->first.temperature_c != r->first.temperature_c || now->first.humidity_pct != r->first.humidity_pct ||
            now->second != r->second)
          record_reading(*now, "before", what);
        r = now;
        if (lim.admits(r->first)) break;
      }
      const double held_s = std::chrono::duration<double>(Clock::now() - w0).count();
      leave_wait("the environment is back within " + limits_text);
      record_event("environment", {{"kind", "hold"}, {"before", what}, {"from_ns", t0}, {"to_ns", gps_time_now_ns()}, {"held_s", held_s},
                                   {"reason", why}});
      char held[32];
      std::snprintf(held, sizeof held, "%.0f", held_s);
      jobs.add_deviation(job.id, "environment: held " + std::string(held) + " s before " + what + ": " + why);
      publish_job(job.id);
    };
    std::optional<core::GpsTimeNs> watched_at;  // device time of the last reading while recording
    int excursion_step = -1;                     // the step whose excursion is recorded already
    auto watch_environment = [&](core::GpsTimeNs t, int step_seq) {
      constexpr core::GpsTimeNs kEvery = 60 * core::kNsPerSecond;
      if (watched_at && t >= *watched_at && t - *watched_at < kEvery) return;
      watched_at = t;
      const auto r = read_environment();
      if (!r) return;
      record_reading(*r, "during", "step " + std::to_string(step_seq));
      if (lim.admits(r->first) || excursion_step == step_seq) return;
      excursion_step = step_seq;
      const std::string why = reading_text(r->first) + " is outside " + limits_text + " (§6.1)";
      record_event("environment", {{"kind", "excursion"}, {"step", step_seq}, {"device_time_ns", t}, {"source", r->second},
                                   {"temperature_c", r->first.temperature_c}, {"humidity_pct", r->first.humidity_pct}});
      jobs.add_deviation(job.id, "environment: " + why + " during step " + std::to_string(step_seq) +
                                     " of the record (the step was not cut; the job holds before the next)");
      publish_job(job.id);
    };
    try {
      ProcedureContext ctx{job.id, st, devices, recorder, steps, samples, progress, check_continue, live, ask, await_operator,
                           check_environment, watch_environment};
      // A resumed job: the steps it completed before the interruption are kept and skipped.
      ctx.steps_done_before = static_cast<int>(steps.for_job(job.id).size());
      ctx.next_step_seq = 0;

      // The simulator's IMU error model (§7.2.5.1 a): the table results of the
      // job named in the request, or of this job's own table items, analysed
      // from the record so far (they run first); on the step's record.
      std::optional<core::ImuErrorModel> sim_imu;
      const SimulatorImu imu_model = [&]() -> const core::ImuErrorModel& {
        if (sim_imu) return *sim_imu;
        std::vector<db::ResultRow> rows;
        if (req.simulator.imu_from_job > 0) {
          rows = results.for_job(req.simulator.imu_from_job);
          if (rows.empty())
            throw std::runtime_error("job " + std::to_string(req.simulator.imu_from_job) +
                                     " has no results to feed the simulator's IMU error model");
        } else if (has_table_item(req)) {
          JobRequest table = req;
          table.items.clear();
          for (const auto i : req.items)
            if (!is_simulator_item(i) && i != Item::Appearance) table.items.push_back(i);
          try {
            rows = analyse_job(db, job.id, table, st);
          } catch (const std::invalid_argument& e) {
            throw std::runtime_error(std::string("the table results for the simulator's IMU could not be analysed: ") + e.what());
          }
        }
        sim_imu = simulator_imu_model(rows);
        return *sim_imu;
      };
      const auto planned = [&](Item item) { return planned_item_s(item, req); };
      // The plan: each item's device time, for the job's progress.
      const std::vector<Item> order = run_order(req);
      double total_s = 0, done_s = 0;
      for (const auto item : order) total_s += planned(item);
      update_live(rt, [&](LiveJob& l) { l = LiveJob{order, 0, total_s, 0.0, 0.0, false, Clock::now(), 0}; });
      for (const auto item : order) {
        const double item_s = planned(item);
        const std::string label(to_string(item));
        const PhaseProgress item_progress = [&](double f, const std::string& m) {
          progress(total_s > 0 ? (done_s + std::clamp(f, 0.0, 1.0) * item_s) / total_s : 0.0, label + ": " + m);
        };
        // The road logs were taken elsewhere; the simulator checks before each of its runs.
        if (!is_road(req, item) && !runs_on_simulator(req, item)) check_environment(label);
        procedure_of(item).run(ctx, req, imu_model, item_progress);
        done_s += item_s;
        update_live(rt, [&](LiveJob& l) { ++l.item_index; });
      }
      devices.release();
      recorder.flush();

      // Acquisition is over: the results come from the stored record alone.
      if (!jobs.transition(job.id, "running", "analysing", "analysing the record of " + record_summary(job.id)))
        throw std::runtime_error("the job left 'running' while its station held it");
      current = "analysing";
      publish_job(job.id);
      // The record is complete and append-only: its hash is taken on a second
      // thread while the estimators read it (a whole first calibration: about
      // 600 MB of payload, seconds of SHA-256).
      auto hashing = std::async(std::launch::async, [reader = db::Database::reader_beside(db), id = job.id] {
        return db::SampleStore(reader).record_hash(id);
      });
      std::vector<db::ResultRow> rows;
      try {
        rows = analyse_job(db, job.id, req, st);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(std::string("the analysis of the record failed: ") + e.what());
      }
      const std::string hash = hashing.get();
      for (auto& r : rows) {
        r.job_id = job.id;
        r.record_hash = hash;
      }
      results.add(rows);
      final_state = "done";
      final_message = std::to_string(rows.size()) + " results from " + record_summary(job.id);
    } catch (const JobCancelled& e) {
      final_state = "cancelled";
      final_message = e.what();
    } catch (const JobInterrupted& e) {
      final_state = "interrupted";
      final_message = e.what();
    } catch (const drivers::DeviceError& e) {
      final_message = e.what();
      // Nothing the station sends reaches a table whose link is lost: say what stops it.
      if (devices.table_link_lost())
        final_message += "; the station can no longer command the table: its own watchdog decelerates every axis to rest";
    } catch (const std::exception& e) {
      final_message = current == "analysing" ? std::string(e.what()) : std::string("the procedure failed: ") + e.what();
    }
    // Keep every sample recorded so far, whatever happened.
    try {
      recorder.flush();
    } catch (const std::exception& e) {
      final_state = "failed";
      final_message += std::string("; and the last samples could not be stored: ") + e.what();
    }
    devices.release();  // table stopped, scenario stopped and RF off, links closed
    if (final_state != "done") final_message += " (" + record_summary(job.id) + " kept in the record)";
    const auto from = job_state_from(current), to = job_state_from(final_state);
    if (!from || !to || !can_transition(*from, *to))
      spdlog::error("job {}: no transition from '{}' to '{}'", job.id, current, final_state);
    if (!jobs.transition(job.id, current, final_state, final_message))
      spdlog::error("job {}: it left '{}' while the runner held it; '{}' not recorded", job.id, current, final_state);
    record("station:" + st.id, "job." + final_state, "job " + std::to_string(job.id) + ": " + final_message);
    publish_job(job.id);
    spdlog::info("job {} on {}: {} — {}", job.id, st.id, final_state, final_message);
  }
};

JobService::JobService(std::shared_ptr<db::Database> db, EventBus& events) : impl_(std::make_unique<Impl>(db, events)) {
  // Each job left running by the last process is interrupted now: audited and
  // published like any change of state, so webhooks tell the LIMS.
  for (auto id : impl_->jobs.mark_running_interrupted()) {
    spdlog::warn("job {} was running when the server stopped: marked interrupted (its partial record is kept)", id);
    impl_->record("server", "job.interrupted", "job " + std::to_string(id) + ": navcal stopped while it was running");
    impl_->publish_job(id);
  }
}

JobService::~JobService() { shutdown(); }

void JobService::add_station(std::shared_ptr<Station> station) {
  auto rt = std::make_unique<Impl::StationRuntime>();
  rt->station = std::move(station);
  auto* p = rt.get();
  {
    std::lock_guard lk(impl_->m);
    if (impl_->stations.count(p->station->id)) throw std::invalid_argument("station '" + p->station->id + "' is registered twice");
    impl_->stations.emplace(p->station->id, std::move(rt));
  }
  p->runner = std::thread([this, p] { impl_->runner_loop(*p); });
}

void JobService::shutdown() noexcept {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  impl_->cv.notify_all();
  for (auto& [id, rt] : impl_->stations)
    if (rt->runner.joinable()) rt->runner.join();
}

namespace {
/// Refuses a job whose items need devices the station lacks, naming each.
void refuse_missing_devices(const Station& station, const JobRequest& req) {
  const auto missing = missing_devices(station, req);
  if (missing.empty()) return;
  std::string detail = "station " + station.id + " cannot run ";
  for (std::size_t i = 0; i < missing.size(); ++i) {
    detail += (i ? "; " : "") + std::string(to_string(missing[i].item)) + " (no ";
    for (std::size_t d = 0; d < missing[i].devices.size(); ++d)
      detail += (d ? ", no " : "") + std::string(to_string(missing[i].devices[d]));
    detail += ")";
  }
  std::string has;
  for (const auto& d : station.devices) has += (has.empty() ? "" : ", ") + d.kind + " " + d.protocol;
  detail += "; its devices: " + (has.empty() ? std::string("none") : has) + ". Choose other items or another station";
  throw Refusal(RefusalKind::Invalid, "Station lacks devices", detail, "/items");
}
}  // namespace

nlohmann::json JobService::create(const nlohmann::json& body, const std::string& user) {
  if (!body.is_object()) throw Refusal(RefusalKind::Invalid, "Invalid job request", "the request body must be a JSON object");
  double limit_dps = 400;
  std::shared_ptr<const Station> station;
  if (body.contains("station") && body["station"].is_string()) {
    std::lock_guard lk(impl_->m);
    auto it = impl_->stations.find(body["station"].get<std::string>());
    if (it == impl_->stations.end()) {
      std::string ids;
      for (auto& [id, rt] : impl_->stations) ids += (ids.empty() ? "" : ", ") + id;
      throw Refusal(RefusalKind::NotFound, "Unknown station", "no station '" + body["station"].get<std::string>() + "' (stations: " + ids + ")", "/station");
    }
    station = it->second->station;
    if (station->inner_rate_limit_radps > 0) limit_dps = core::radps_to_dps(station->inner_rate_limit_radps);
  }
  const JobRequest req = parse_job_request(body, {limit_dps});
  if (station) refuse_missing_devices(*station, req);
  JobRequest checked = req;
  if (req.terminal > 0) {
    const auto t = impl_->registers.terminal(req.terminal);
    if (!t) throw Refusal(RefusalKind::Invalid, "Invalid job request", "no terminal " + std::to_string(req.terminal) + " is registered", "/terminal");
    if (req.customer > 0 && req.customer != t->customer_id)
      throw Refusal(RefusalKind::Invalid, "Invalid job request",
                     "terminal " + std::to_string(req.terminal) + " belongs to customer " + std::to_string(t->customer_id) +
                         ", not " + std::to_string(req.customer),
                     "/terminal");
    checked.customer = t->customer_id;
  }
  if (checked.customer > 0 && !impl_->registers.customer(checked.customer))
    throw Refusal(RefusalKind::Invalid, "Invalid job request", "no customer " + std::to_string(checked.customer) + " is registered", "/customer");
  if (req.simulator.imu_from_job > 0) {
    const auto from = impl_->jobs.get(req.simulator.imu_from_job);
    if (!from || impl_->results.for_job(req.simulator.imu_from_job).empty())
      throw Refusal(RefusalKind::Invalid, "Invalid job request",
                     "job " + std::to_string(req.simulator.imu_from_job) +
                         (from ? " has no results" : " does not exist") + ": the simulator's IMU takes a job's table results",
                     "/params/simulator/imu_from_job");
  }
  const auto id = impl_->jobs.create(checked.station, checked.to_json().dump(), user, checked.priority);
  impl_->record(user, "job.create", "job " + std::to_string(id) + " on " + checked.station + ": " + checked.to_json().dump());
  impl_->cv.notify_all();
  impl_->publish_job(id);
  return get(id);
}

nlohmann::json JobService::get(std::int64_t id) const {
  auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  return impl_->job_view(*j);
}

nlohmann::json JobService::list(int limit, const std::string& cursor) const {
  const std::int64_t before = page_start(limit, cursor);
  auto rows = impl_->jobs.list(limit + 1, before);
  json out = {{"jobs", json::array()}, {"next_cursor", nullptr}};
  for (std::size_t i = 0; i < rows.size() && i < static_cast<std::size_t>(limit); ++i) out["jobs"].push_back(impl_->job_view(rows[i]));
  if (rows.size() > static_cast<std::size_t>(limit)) out["next_cursor"] = std::to_string(rows[static_cast<std::size_t>(limit) - 1].id);
  return out;
}

nlohmann::json JobService::results(std::int64_t id) const {
  auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  json out = {{"job_id", id}, {"state", j->state}, {"results", json::array()}};
  // The terminal's registered specification, where the job names one.
  json limits = json::object();
  const json req = json::parse(j->request_json, nullptr, false);
  if (!req.is_discarded() && req.contains("terminal"))
    if (const auto t = impl_->registers.terminal(req["terminal"].get<std::int64_t>()))
      limits = json::parse(t->limits_json, nullptr, false);
  for (const auto& r : impl_->results.for_job(id)) {
    json row = result_json(r);
    const std::string key = r.item + "." + r.quantity;
    if (limits.is_object() && limits.contains(key) && limits[key].is_number()) {
      const double limit = limits[key].get<double>(), v = std::abs(r.value);
      row["limit"] = limit;
      if (std::isfinite(r.U)) {
        // ILAC-G8:2019 simple acceptance with a guard band of U: a decision
        // only where the interval value ± U lies wholly on one side of the limit.
        row["conforms"] = v + r.U <= limit ? json(true) : v - r.U > limit ? json(false) : json(nullptr);
        row["decision_rule"] = "ILAC-G8 guarded acceptance, w = U: conforms when |value| + U <= limit, does not when "
                               "|value| - U > limit, undecided (null) between";
      } else {
        row["conforms"] = v <= limit;
        row["decision_rule"] = "simple acceptance on |value| (no uncertainty stated for this result)";
      }
    }
    out["results"].push_back(row);
  }
  return out;
}

std::string JobService::record_csv(std::int64_t id) const {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  std::ostringstream out;
  write_turntable_record_csv(impl_->db, id, out);
  return std::move(out).str();
}

nlohmann::json JobService::steps(std::int64_t id) const {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  json out = {{"job_id", id}, {"steps", json::array()}};
  std::map<std::string, int> runs;  // the run of a step within its item and kind (1, 2, …)
  for (const auto& s : impl_->steps.for_job(id)) {
    const int run = ++runs[s.item + "/" + s.kind];
    json params = json::parse(s.params_json, nullptr, false);
    if (params.is_discarded()) params = json::object();
    out["steps"].push_back({{"seq", s.seq}, {"item", s.item}, {"run", run}, {"kind", s.kind},
                            {"orientation", s.orientation}, {"heading_deg", s.heading_deg}, {"rate_dps", s.rate_dps},
                            {"t_start_ns", s.t_start_ns}, {"t_end_ns", s.t_end_ns}, {"state", "done"}, {"params", params}});
  }
  return out;
}

namespace {
const char* stream_kind_name(db::SampleStore::StreamKind k) {
  switch (k) {
    case db::SampleStore::StreamKind::Imu: return "imu";
    case db::SampleStore::StreamKind::Nav: return "nav";
    case db::SampleStore::StreamKind::Events: return "events";
  }
  return "events";
}
}  // namespace

nlohmann::json JobService::streams(std::int64_t id) const {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  const auto digest = impl_->digest_of(id);
  const auto summaries = impl_->samples.streams(id);
  json out = {{"job_id", id}, {"record_sha256", digest.record_sha256}, {"streams", json::array()}};
  for (const auto& s : summaries) {
    const auto d = std::find_if(digest.streams.begin(), digest.streams.end(), [&](const auto& x) { return x.name == s.name; });
    out["streams"].push_back({{"name", s.name}, {"kind", stream_kind_name(s.kind)}, {"count", s.count},
                              {"sha256", d != digest.streams.end() ? d->sha256 : std::string()}, {"csv", s.name + ".csv"}});
  }
  return out;
}

std::string JobService::stream_csv(std::int64_t id, const std::string& name, std::int64_t from_ns,
                                   std::int64_t to_ns) const {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  std::optional<db::SampleStore::StreamKind> kind;
  std::string names;
  for (const auto& s : impl_->samples.streams(id)) {
    if (s.name == name) kind = s.kind;
    names += (names.empty() ? "" : ", ") + s.name;
  }
  if (!kind)
    throw Refusal(RefusalKind::NotFound, "Unknown stream",
                   "job " + std::to_string(id) + " has no stream '" + name + "' (streams: " + (names.empty() ? "none" : names) + ")");
  if (to_ns < from_ns) throw Refusal(RefusalKind::Invalid, "Invalid query", "to_ns is before from_ns", "to_ns");
  std::ostringstream out;
  if (*kind == db::SampleStore::StreamKind::Imu) {
    write_turntable_record_csv(impl_->db, id, out, {from_ns, to_ns});
  } else if (*kind == db::SampleStore::StreamKind::Nav) {
    // The navcal CSV columns `navcal analyze nav|outage` reads (with the solution column).
    drivers::formats::write_nav_csv(out, impl_->samples.read_nav(id, name, from_ns, to_ns));
  } else {
    // Event streams (operator, environment): the time tag and the event's JSON text.
    out << "t_ns,event\n";
    for (const auto& e : impl_->samples.read_events(id, name)) {
      if (e.t_ns < from_ns || e.t_ns > to_ns) continue;
      std::string q = e.json;
      for (std::size_t p = 0; (p = q.find('"', p)) != std::string::npos; p += 2) q.insert(p, 1, '"');
      out << e.t_ns << ",\"" << q << "\"\n";
    }
  }
  return std::move(out).str();
}

nlohmann::json JobService::cancel(std::int64_t id, const std::string& user) {
  auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  // Compare-and-set: the runner may take the job between the read and the write;
  // then it is running, and the cancel goes to the runner instead.
  if (j->state == "queued" &&
      impl_->jobs.transition(id, "queued", "cancelled", "cancelled by " + user + " before it started")) {
    impl_->record(user, "job.cancel", "job " + std::to_string(id) + " (queued: it will never start)");
    impl_->publish_job(id);
    return get(id);
  }
  if (j->state == "queued") j = impl_->jobs.get(id);
  if (j->state == "running" || j->state == "awaiting_operator") {
    {
      std::lock_guard lk(impl_->m);
      auto it = impl_->stations.find(j->station);
      if (it != impl_->stations.end() && it->second->current_job == id) it->second->cancel_current = true;
    }
    impl_->prompt_cv.notify_all();
    impl_->record(user, "job.cancel", "job " + std::to_string(id) + " (" + j->state + ": its devices are being left safe)");
  } else if (j->state == "analysing") {
    throw Refusal(RefusalKind::Conflict, "Job is analysing",
                   "job " + std::to_string(id) + " has finished acquiring and is analysing its record; it cannot be cancelled");
  } else {
    throw Refusal(RefusalKind::Conflict, "Job already finished", "job " + std::to_string(id) + " is " + j->state + " and cannot be cancelled");
  }
  return get(id);
}

nlohmann::json JobService::resume(std::int64_t id, const std::string& user) {
  auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  const auto done = impl_->steps.for_job(id).size();
  if (!impl_->jobs.transition(id, "interrupted", "queued",
                              "resumed by " + user + ": queued to continue after its " + std::to_string(done) +
                                  " completed steps"))
    throw Refusal(RefusalKind::Conflict, "Job not interrupted",
                   "job " + std::to_string(id) + " is " + impl_->jobs.get(id)->state + "; only an interrupted job can be resumed");
  impl_->record(user, "job.resume", "job " + std::to_string(id) + " after " + std::to_string(done) + " steps");
  impl_->cv.notify_all();
  impl_->publish_job(id);
  return get(id);
}

nlohmann::json JobService::close(std::int64_t id, const std::string& user, const std::string& reason) {
  auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  if (!impl_->jobs.transition(id, "interrupted", "cancelled", "closed by " + user + ": " + reason))
    throw Refusal(RefusalKind::Conflict, "Job not interrupted",
                   "job " + std::to_string(id) + " is " + impl_->jobs.get(id)->state + "; only an interrupted job can be closed");
  impl_->record(user, "job.close", "job " + std::to_string(id) + ": " + reason);
  impl_->publish_job(id);
  return get(id);
}

namespace {
json prompt_json(const db::PromptRow& p) {
  json choices = json::parse(p.choices_json, nullptr, false);
  if (choices.is_discarded()) choices = json::array();
  return {{"id", p.id},
          {"text", p.text},
          {"choices", choices},
          {"answered", p.answered},
          {"answer", p.answered ? json(p.answer) : json(nullptr)},
          {"remark", p.remark},
          {"answered_by", p.answered ? json(p.answered_by) : json(nullptr)},
          {"asked_at", iso_time_or_null(p.asked_at_ms)},
          {"answered_at", iso_time_or_null(p.answered_at_ms)}};
}
}  // namespace

nlohmann::json JobService::prompts(std::int64_t id) const {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  json out = {{"job_id", id}, {"prompts", json::array()}};
  for (const auto& p : impl_->prompts.for_job(id)) out["prompts"].push_back(prompt_json(p));
  return out;
}

nlohmann::json JobService::answer_prompt(std::int64_t id, const std::string& prompt_id, const std::string& answer,
                                         const std::string& remark, const std::string& user) {
  if (!impl_->jobs.get(id)) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  const auto p = impl_->prompts.get(id, prompt_id);
  if (!p) throw Refusal(RefusalKind::NotFound, "Unknown prompt", "job " + std::to_string(id) + " has asked no prompt '" + prompt_id + "'");
  if (p->answered)
    throw Refusal(RefusalKind::Conflict, "Prompt already answered",
                   "prompt '" + prompt_id + "' was answered '" + p->answer + "' by " + p->answered_by + "; an answer is final");
  const json choices = json::parse(p->choices_json, nullptr, false);
  bool allowed = false;
  std::string list;
  if (choices.is_array())
    for (const auto& c : choices)
      if (c.is_string()) {
        allowed = allowed || c.get<std::string>() == answer;
        list += (list.empty() ? "" : ", ") + c.get<std::string>();
      }
  if (!allowed) throw Refusal(RefusalKind::Invalid, "Invalid answer", "the answer must be one of: " + list + "; got '" + answer + "'", "/answer");
  if (!impl_->prompts.answer(id, prompt_id, answer, remark, user))
    throw Refusal(RefusalKind::Conflict, "Prompt already answered", "prompt '" + prompt_id + "' was answered at the same moment by another client");
  impl_->record(user, "job.prompt.answer",
                "job " + std::to_string(id) + " prompt " + prompt_id + ": " + answer + (remark.empty() ? "" : " (" + remark + ")"));
  impl_->prompt_cv.notify_all();
  return prompt_json(*impl_->prompts.get(id, prompt_id));
}

nlohmann::json JobService::upload_road_log(std::int64_t id, const std::string& log_id, std::string_view body,
                                           const std::string& format_id, std::optional<long> gps_week, const std::string& user) {
  const auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  const auto log = road_log_from(log_id);
  if (!log) throw Refusal(RefusalKind::NotFound, "Unknown log", "a road test has two logs: 'reference' and 'terminal', not '" + log_id + "'");
  const auto format = drivers::formats::parse_format(format_id);
  if (!format)
    throw Refusal(RefusalKind::Invalid, "Invalid query", "unknown format '" + format_id + "' (use auto, gpfpd, inspvax, sbg, nmea or csv)", "format");
  const JobRequest req = stored_job_request(j->request_json, {1e9});
  if (!has_road_item(req))
    throw Refusal(RefusalKind::Conflict, "No road item",
                   "job " + std::to_string(id) + " measures no item on the road (give /params/position/method \"road\" when creating it)");
  if (j->state != "queued" && j->state != "running" && j->state != "awaiting_operator" && j->state != "interrupted")
    throw Refusal(RefusalKind::Conflict, "Job has finished acquiring",
                   "job " + std::to_string(id) + " is " + j->state + ": its record is closed to new logs");
  // One upload of a job at a time: the check and the append are one step.
  std::lock_guard lk(impl_->upload_m);
  const std::string stream = road_stream(*log);
  if (impl_->samples.count(id, stream) > 0)
    throw Refusal(RefusalKind::Conflict, "Log already uploaded",
                   "job " + std::to_string(id) + " holds its " + log_id + " log already (stream " + stream +
                       "); a record is never rewritten: create a new job to analyse other logs");
  const RoadLog other_log = *log == RoadLog::Reference ? RoadLog::Terminal : RoadLog::Reference;
  std::vector<core::NavEpoch> other;
  if (impl_->samples.count(id, road_stream(other_log)) > 0)
    other = impl_->samples.read_nav(id, road_stream(other_log), INT64_MIN, INT64_MAX);
  RoadUpload u;
  try {
    u = parse_road_upload(*log, body, *format, gps_week, other.empty() ? nullptr : &other);
  } catch (const std::invalid_argument& e) {
    throw Refusal(RefusalKind::Invalid, "Unreadable log", e.what());
  }
  json out = {{"job_id", id},
              {"log", log_id},
              {"stream", stream},
              {"bytes", u.bytes},
              {"sha256", u.sha256},
              {"format", std::string(drivers::formats::to_string(u.format))},
              {"epochs", u.epochs.size()},
              {"rejected_lines", u.rejected_lines},
              {"t_first_ns", u.epochs.front().t},
              {"t_last_ns", u.epochs.back().t}};
  if (!u.first_rejection.empty()) out["first_rejection"] = u.first_rejection;
  if (u.sbg_week) out["sbg_week"] = {{"gps_week", *u.sbg_week}, {"from", u.sbg_week_from}};
  json event = out;
  event.erase("job_id");
  event["kind"] = "upload";
  event["by"] = user;
  const db::SampleStore::Event ev{gps_time_now_ns(), event.dump()};
  {
    // The log and its `uploads` event in one transaction: the runner, waiting
    // for both logs, sees a whole log or none of it (it used to start on the
    // first block committed), and a failure half-way leaves nothing behind
    // that would refuse the retry as "already uploaded".
    db::Database::Transaction tx(*impl_->db);
    constexpr std::size_t kBlock = 1000;
    for (std::size_t i = 0; i < u.epochs.size(); i += kBlock)
      impl_->samples.append_nav(id, stream, std::span(u.epochs).subspan(i, std::min(kBlock, u.epochs.size() - i)));
    impl_->samples.append_events(id, "uploads", std::span(&ev, 1));
    tx.commit();
  }
  impl_->record(user, "job.upload", "job " + std::to_string(id) + " " + log_id + " log: " + std::to_string(u.bytes) +
                                        " bytes, sha256 " + u.sha256 + ", " + std::to_string(u.epochs.size()) + " epochs");
  impl_->prompt_cv.notify_all();
  return out;
}

nlohmann::json JobService::enter_environment(std::int64_t id, double temperature_c, double humidity_pct, const std::string& user) {
  const auto j = impl_->jobs.get(id);
  if (!j) throw Refusal(RefusalKind::NotFound, "Unknown job", "no job " + std::to_string(id));
  if (j->state != "queued" && j->state != "running" && j->state != "awaiting_operator" && j->state != "interrupted")
    throw Refusal(RefusalKind::Conflict, "Job has finished acquiring", "job " + std::to_string(id) + " is " + j->state + ": its record is closed");
  EnvironmentLimits limits;
  {
    std::lock_guard lk(impl_->m);
    if (auto it = impl_->stations.find(j->station); it != impl_->stations.end()) limits = it->second->station->environment_limits;
  }
  const json e = {{"kind", "entered"}, {"by", user}, {"temperature_c", temperature_c}, {"humidity_pct", humidity_pct}};
  const db::SampleStore::Event ev{gps_time_now_ns(), e.dump()};
  impl_->samples.append_events(id, "environment", std::span(&ev, 1));
  impl_->record(user, "job.environment", "job " + std::to_string(id) + ": " + json(temperature_c).dump() + " °C, " +
                                             json(humidity_pct).dump() + " % RH entered");
  impl_->prompt_cv.notify_all();
  return {{"job_id", id}, {"temperature_c", temperature_c}, {"humidity_pct", humidity_pct},
          {"within", limits.admits({temperature_c, humidity_pct})}};
}

Registers& JobService::registers() { return impl_->registers; }

nlohmann::json JobService::stations() const {
  std::lock_guard lk(impl_->m);
  json out = {{"stations", json::array()}};
  for (const auto& [id, rt] : impl_->stations) out["stations"].push_back(impl_->station_json(*rt));
  return out;
}

nlohmann::json JobService::station(const std::string& id) const {
  std::lock_guard lk(impl_->m);
  auto it = impl_->stations.find(id);
  if (it == impl_->stations.end()) throw Refusal(RefusalKind::NotFound, "Unknown station", "no station '" + id + "'");
  return impl_->station_json(*it->second);
}

}  // namespace navcal::server::jobs
