#include "navcal/server/jobs/job_service.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <ctime>
#include <sstream>
#include <map>
#include <mutex>
#include <thread>

#include "navcal/core/units.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/server/api_error.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/procedure.hpp"
#include "navcal/server/jobs/record_export.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/core/scale_factor.hpp"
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
  return {{"id", j.id},
          {"station", j.station},
          {"state", j.state},
          {"progress", j.progress},
          {"message", j.message},
          {"items", req.value("items", json::array())},
          {"params", req.value("params", json::object())},
          {"created_by", j.created_by},
          {"created_at", iso_time_or_null(j.created_at_ms)},
          {"started_at", iso_time_or_null(j.started_at_ms)},
          {"finished_at", iso_time_or_null(j.finished_at_ms)}};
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
  json budget = json::parse(r.budget_json.empty() ? "null" : r.budget_json, nullptr, false);
  if (!budget.is_discarded() && !budget.is_null()) j["budget"] = budget;
  return j;
}

}  // namespace

struct JobService::Impl {
  struct StationRuntime {
    std::shared_ptr<Station> station;
    std::thread runner;
    std::int64_t current_job = 0;
    std::atomic<bool> cancel_current{false};
  };

  std::shared_ptr<db::Database> db;
  EventBus& events;
  db::JobRepository jobs;
  db::StepRepository steps;
  db::SampleStore samples;
  db::ResultRepository results;
  db::AuditLog audit;

  mutable std::mutex m;
  std::condition_variable cv;
  std::map<std::string, std::unique_ptr<StationRuntime>> stations;
  std::atomic<bool> stopping{false};

  Impl(std::shared_ptr<db::Database> d, EventBus& e)
      : db(d), events(e), jobs(d), steps(d), samples(d), results(d), audit(d) {}

  void publish_job(std::int64_t id) {
    if (auto j = jobs.get(id)) events.publish(json{{"type", "job.updated"}, {"job", job_json(*j)}}.dump());
  }

  json station_json(const StationRuntime& rt) const {
    const Station& s = *rt.station;
    json devices = json::array();
    for (const auto& d : s.devices) devices.push_back({{"kind", d.kind}, {"protocol", d.protocol}, {"endpoint", d.endpoint}});
    int queued = 0;
    for (const auto& j : jobs.list(500))
      if (j.station == s.id && j.state == "queued") ++queued;
    json out = {{"id", s.id},
                {"name", s.name},
                {"kind", s.kind},
                {"state", rt.current_job ? "busy" : "idle"},
                {"current_job", rt.current_job ? json(rt.current_job) : json(nullptr)},
                {"queue_length", queued},
                {"latitude_deg", core::rad_to_deg(s.latitude_rad)},
                {"height_m", s.height_m},
                {"devices", devices}};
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
        job = jobs.next_queued(rt.station->id);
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
          jobs.set_state(job->id, "failed", std::string("internal error: ") + e.what());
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
    const json req_json = json::parse(job.request_json);
    JobRequest req = parse_job_request(req_json, {core::radps_to_dps(st.inner_rate_limit_radps)});

    jobs.set_state(job.id, "running", "connecting to the station's devices");
    publish_job(job.id);
    spdlog::info("job {} on {}: started", job.id, st.id);

    // Progress events are throttled on the wall clock: the UI needs a few per second.
    auto last_publish = Clock::now() - std::chrono::seconds(1);
    auto last_live = last_publish;
    std::string last_message;
    auto progress = [&](double f, const std::string& msg) {
      const auto now = Clock::now();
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
    // Outlives the step (the guard inside stops it first) so that a failure can
    // say whether the station could still command the table.
    std::unique_ptr<drivers::Turntable> table;
    try {
      table = st.make_turntable();
      table->connect();
      drivers::TableSafeGuard guard(*table);  // table stopped on every exit path
      auto terminal = st.make_terminal();
      terminal->open();
      ProcedureContext ctx{job.id, st, *table, *terminal, *st.fixture, recorder, steps, progress, check_continue, live};

      std::vector<db::ResultRow> rows;
      for (const auto& item : req.items) {
        if (item == "scale_factor") {
          auto r = run_scale_factor(ctx, req.scale_factor);
          for (auto& row : r) {
            row.estimator_version = core::ScaleFactorEstimator::kVersion;
            row.params_json = req.scale_factor.to_json().dump();
          }
          rows.insert(rows.end(), r.begin(), r.end());
        }
      }
      table->stop_all();
      terminal->close();
      recorder.flush();
      const std::string hash = samples.record_hash(job.id);
      for (auto& r : rows) {
        r.job_id = job.id;
        r.record_hash = hash;
      }
      results.add(rows);
      final_state = "done";
      final_message = std::to_string(rows.size()) + " results from " + std::to_string(recorder.count()) + " samples";
    } catch (const JobCancelled& e) {
      final_state = "cancelled";
      final_message = e.what();
    } catch (const JobInterrupted& e) {
      final_state = "interrupted";
      final_message = e.what();
    } catch (const drivers::DeviceError& e) {
      final_message = e.what();
      // Nothing the station sends reaches a table whose link is lost: say what stops it.
      if (table && table->link_state() == drivers::LinkState::LinkLost)
        final_message += "; the station can no longer command the table: its own watchdog decelerates every axis to rest";
    } catch (const std::exception& e) {
      final_message = std::string("the procedure failed: ") + e.what();
    }
    // Keep every sample recorded so far, whatever happened.
    try {
      recorder.flush();
    } catch (const std::exception& e) {
      final_state = "failed";
      final_message += std::string("; and the last samples could not be stored: ") + e.what();
    }
    table.reset();  // the step's guard has stopped it: close the link
    if (final_state != "done") final_message += " (" + std::to_string(recorder.count()) + " samples kept in the record)";
    jobs.set_state(job.id, final_state, final_message);
    if (final_state == "done") jobs.set_progress(job.id, 1.0, final_message);
    try {
      audit.append("station:" + st.id, "job." + final_state, "job " + std::to_string(job.id) + ": " + final_message);
    } catch (const std::exception& e) {
      spdlog::error("audit log: {}", e.what());
    }
    publish_job(job.id);
    spdlog::info("job {} on {}: {} — {}", job.id, st.id, final_state, final_message);
  }
};

JobService::JobService(std::shared_ptr<db::Database> db, EventBus& events) : impl_(std::make_unique<Impl>(db, events)) {
  for (auto id : impl_->jobs.mark_running_interrupted())
    spdlog::warn("job {} was running when the server stopped: marked interrupted (its partial record is kept)", id);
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

nlohmann::json JobService::create(const nlohmann::json& body, const std::string& user) {
  if (!body.is_object()) throw ApiError(400, "Invalid job request", "the request body must be a JSON object");
  double limit_dps = 400;
  if (body.contains("station") && body["station"].is_string()) {
    std::lock_guard lk(impl_->m);
    auto it = impl_->stations.find(body["station"].get<std::string>());
    if (it == impl_->stations.end()) {
      std::string ids;
      for (auto& [id, rt] : impl_->stations) ids += (ids.empty() ? "" : ", ") + id;
      throw ApiError(404, "Unknown station", "no station '" + body["station"].get<std::string>() + "' (stations: " + ids + ")", "/station");
    }
    if (it->second->station->inner_rate_limit_radps > 0) limit_dps = core::radps_to_dps(it->second->station->inner_rate_limit_radps);
  }
  const JobRequest req = parse_job_request(body, {limit_dps});
  const auto id = impl_->jobs.create(req.station, req.to_json().dump(), user);
  impl_->audit.append(user, "job.create", "job " + std::to_string(id) + " on " + req.station + ": " + req.to_json().dump());
  impl_->cv.notify_all();
  impl_->publish_job(id);
  return get(id);
}

nlohmann::json JobService::get(std::int64_t id) const {
  auto j = impl_->jobs.get(id);
  if (!j) throw ApiError(404, "Unknown job", "no job " + std::to_string(id));
  return job_json(*j);
}

nlohmann::json JobService::list(int limit, const std::string& cursor) const {
  if (limit < 1 || limit > 500) throw ApiError(400, "Invalid query", "limit must be within 1…500", "limit");
  std::int64_t before = 0;
  if (!cursor.empty()) {
    try {
      std::size_t used = 0;
      before = std::stoll(cursor, &used);
      if (used != cursor.size() || before <= 0) throw std::invalid_argument("cursor");
    } catch (const std::exception&) {
      throw ApiError(400, "Invalid query", "cursor must be a value returned as next_cursor", "cursor");
    }
  }
  auto rows = impl_->jobs.list(limit + 1, before);
  json out = {{"jobs", json::array()}, {"next_cursor", nullptr}};
  for (std::size_t i = 0; i < rows.size() && i < static_cast<std::size_t>(limit); ++i) out["jobs"].push_back(job_json(rows[i]));
  if (rows.size() > static_cast<std::size_t>(limit)) out["next_cursor"] = std::to_string(rows[static_cast<std::size_t>(limit) - 1].id);
  return out;
}

nlohmann::json JobService::results(std::int64_t id) const {
  auto j = impl_->jobs.get(id);
  if (!j) throw ApiError(404, "Unknown job", "no job " + std::to_string(id));
  json out = {{"job_id", id}, {"state", j->state}, {"results", json::array()}};
  for (const auto& r : impl_->results.for_job(id)) out["results"].push_back(result_json(r));
  return out;
}

std::string JobService::record_csv(std::int64_t id) const {
  if (!impl_->jobs.get(id)) throw ApiError(404, "Unknown job", "no job " + std::to_string(id));
  std::ostringstream out;
  write_turntable_record_csv(impl_->db, id, out);
  return std::move(out).str();
}

nlohmann::json JobService::cancel(std::int64_t id, const std::string& user) {
  auto j = impl_->jobs.get(id);
  if (!j) throw ApiError(404, "Unknown job", "no job " + std::to_string(id));
  if (j->state == "queued") {
    impl_->jobs.set_state(id, "cancelled", "cancelled by " + user + " before it started");
    impl_->audit.append(user, "job.cancel", "job " + std::to_string(id));
    impl_->publish_job(id);
  } else if (j->state == "running") {
    std::lock_guard lk(impl_->m);
    auto it = impl_->stations.find(j->station);
    if (it != impl_->stations.end() && it->second->current_job == id) it->second->cancel_current = true;
    impl_->audit.append(user, "job.cancel", "job " + std::to_string(id) + " (running: the table is being stopped)");
  } else {
    throw ApiError(409, "Job already finished", "job " + std::to_string(id) + " is " + j->state + " and cannot be cancelled");
  }
  return get(id);
}

nlohmann::json JobService::stations() const {
  std::lock_guard lk(impl_->m);
  json out = {{"stations", json::array()}};
  for (const auto& [id, rt] : impl_->stations) out["stations"].push_back(impl_->station_json(*rt));
  return out;
}

nlohmann::json JobService::station(const std::string& id) const {
  std::lock_guard lk(impl_->m);
  auto it = impl_->stations.find(id);
  if (it == impl_->stations.end()) throw ApiError(404, "Unknown station", "no station '" + id + "'");
  return impl_->station_json(*it->second);
}

}  // namespace navcal::server::jobs
