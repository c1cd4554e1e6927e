#pragma once
// The jobs service the routes call: validation, queueing per station, runners,
// progress events, results. Routes stay thin functions over this.
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/server/event_bus.hpp"

namespace navcal::db { class Database; }

namespace navcal::server::jobs {

struct Station;  // defined in station.hpp
class Registers;  // registers.hpp

class JobService {
 public:
  /// Jobs the last process left running, awaiting the operator or analysing
  /// become `interrupted` here, each audited and published as `job.updated`
  /// (subscribe the webhook dispatcher first, so that the LIMS hears of them).
  JobService(std::shared_ptr<db::Database> db, EventBus& events);
  ~JobService();

  /// Registers a station and starts its runner thread. Call before serving.
  void add_station(std::shared_ptr<Station> station);
  /// Stops the runners (the running job's devices are left safe, the job interrupted).
  void shutdown() noexcept;

  /// POST /api/v1/jobs. Validates (throws Refusal Invalid/NotFound naming the field),
  /// normalises (defaults filled), stores, queues. Returns the job JSON ({"id", "state", …}).
  nlohmann::json create(const nlohmann::json& body, const std::string& user);
  /// GET /api/v1/jobs/{id} → {"id","station","state","progress","message","items","params","created_at",…}; NotFound Refusal.
  nlohmann::json get(std::int64_t id) const;
  /// GET /api/v1/jobs?limit=&cursor= → {"jobs": [...], "next_cursor": "…"|null}.
  nlohmann::json list(int limit, const std::string& cursor) const;
  /// GET /api/v1/jobs/{id}/results → {"results": [{"item","axis","quantity","value","unit","U","k"}, …]}.
  nlohmann::json results(std::int64_t id) const;
  /// GET /api/v1/jobs/{id}/record.csv → the raw turntable record in the layout of
  /// `navcal analyze imu` (see record_export.hpp); NotFound Refusal.
  std::string record_csv(std::int64_t id) const;
  /// GET /api/v1/jobs/{id}/steps → {"steps": [{"seq","item","run","kind","orientation","heading_deg",
  /// "rate_dps","t_start_ns","t_end_ns","state"}]}: the tagged intervals of the record; NotFound Refusal.
  nlohmann::json steps(std::int64_t id) const;
  /// GET /api/v1/jobs/{id}/streams → {"streams": [{"name","count","sha256"}]}; NotFound Refusal.
  nlohmann::json streams(std::int64_t id) const;
  /// GET /api/v1/jobs/{id}/streams/{name}.csv: `terminal.imu` in the layout of
  /// `navcal analyze imu` (the rows inside steps); `terminal.nav` and
  /// `simulator.truth` in the navcal CSV columns `navcal analyze nav|outage`
  /// read; `operator` and `environment` as `t_ns,event` (the event's JSON);
  /// within [from_ns, to_ns] of time tags; NotFound Refusal for a stream the job
  /// does not have.
  std::string stream_csv(std::int64_t id, const std::string& name, std::int64_t from_ns, std::int64_t to_ns) const;
  /// POST /api/v1/jobs/{id}/cancel → job JSON.
  nlohmann::json cancel(std::int64_t id, const std::string& user);
  /// POST /api/v1/jobs/{id}/resume: an interrupted job is queued again and
  /// continues after the steps it completed (they are kept, not re-recorded);
  /// Conflict Refusal for a job that is not interrupted.
  nlohmann::json resume(std::int64_t id, const std::string& user);
  /// POST /api/v1/jobs/{id}/close {"reason"}: an interrupted job is closed
  /// (cancelled) with the reason; its partial record is kept. Conflict otherwise.
  nlohmann::json close(std::int64_t id, const std::string& user, const std::string& reason);
  /// GET /api/v1/jobs/{id}/prompts → {"prompts": [{"id","text","choices","answered","answer","remark",
  /// "answered_by","asked_at","answered_at"}]}, in the order asked; NotFound Refusal.
  nlohmann::json prompts(std::int64_t id) const;
  /// POST /api/v1/jobs/{id}/prompts/{pid} {"answer", "remark"}: the answer must
  /// be one of the prompt's choices (Invalid); a prompt is answered once
  /// (Conflict); NotFound for an unknown job or prompt. Returns the prompt.
  nlohmann::json answer_prompt(std::int64_t id, const std::string& prompt_id, const std::string& answer,
                               const std::string& remark, const std::string& user);
  /// POST /api/v1/jobs/{id}/uploads/{reference|terminal}: a road-test log as
  /// the body, parsed (format "auto" detects it, or gpfpd, inspvax, sbg, nmea,
  /// csv), stored as the record's `road.<log>` stream and described on its
  /// `uploads` stream. `gps_week` dates an sbgCenter export (else the other
  /// log's week is taken). Invalid for a log that cannot be read, NotFound
  /// for an unknown job or log, Conflict for a job without a road item, one that has
  /// finished acquiring, or a log uploaded already (a record is never rewritten).
  /// Returns {"job_id","log","stream","bytes","sha256","format","epochs",
  /// "rejected_lines","first_rejection"?,"sbg_week"?,"t_first_ns","t_last_ns"}.
  nlohmann::json upload_road_log(std::int64_t id, const std::string& log, std::string_view body, const std::string& format,
                                 std::optional<long> gps_week, const std::string& user);
  /// POST /api/v1/jobs/{id}/environment {"temperature_c", "humidity_pct"}: a
  /// reading entered by a person (a station without a sensor, or to end a
  /// hold), recorded on the `environment` stream and audited; Conflict for a
  /// finished job. Returns {"job_id", "temperature_c", "humidity_pct", "within"}.
  nlohmann::json enter_environment(std::int64_t id, double temperature_c, double humidity_pct, const std::string& user);
  /// Customers, terminals and standards (the routes call it directly).
  Registers& registers();
  /// GET /api/v1/stations → {"stations": [{"id","name","state","current_job", "devices": [...]}, …]}.
  nlohmann::json stations() const;
  /// GET /api/v1/stations/{id}; NotFound Refusal.
  nlohmann::json station(const std::string& id) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::server::jobs
