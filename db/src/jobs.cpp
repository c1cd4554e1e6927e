// JobRepository and StepRepository.
#include <sqlite3.h>

#include <algorithm>
#include <cmath>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

constexpr std::string_view kJobColumns =
    "id, station, state, progress, message, request_json, created_by, created_at_ms, started_at_ms, finished_at_ms,"
    " priority, revision";

JobRow read_job(const Statement& st) {
  JobRow j;
  j.id = st.col_int(0);
  j.station = st.col_text(1);
  j.state = st.col_text(2);
  j.progress = st.col_double(3);
  j.message = st.col_text(4);
  j.request_json = st.col_text(5);
  j.created_by = st.col_text(6);
  j.created_at_ms = st.col_int(7);
  j.started_at_ms = st.col_int(8);
  j.finished_at_ms = st.col_int(9);
  j.priority = static_cast<int>(st.col_int(10));
  j.revision = st.col_int(11);
  return j;
}

std::string select_jobs(std::string_view rest) {
  return "SELECT " + std::string(kJobColumns) + " FROM jobs " + std::string(rest);
}

/// Steps a statement with `RETURNING id` to completion; the ids it touched.
std::vector<std::int64_t> returned_ids(Statement& st) {
  std::vector<std::int64_t> ids;
  while (st.step()) ids.push_back(st.col_int(0));
  return ids;
}

// The states in which a job has stopped; entering one stamps finished_at.
constexpr std::string_view kFinishedStates = "('done', 'failed', 'cancelled', 'interrupted')";

}  // namespace

// ---- jobs ---------------------------------------------------------------------

std::int64_t JobRepository::create(const std::string& station, const std::string& request_json,
                                   const std::string& created_by, int priority) {
  if (station.empty()) throw DbError("cannot create a job without a station");
  return detail::with_purpose("creating a job for station '" + station + "'", [&] {
    auto st = db_->prepare(
        "INSERT INTO jobs (station, state, progress, message, request_json, created_by, created_at_ms, priority)"
        " VALUES (?, 'queued', 0, '', ?, ?, ?, ?)");
    st.bind(1, station).bind(2, request_json).bind(3, created_by).bind(4, detail::now_ms()).bind(5, priority).run();
    return db_->last_insert_id();  // still under the Statement's lock
  });
}

std::optional<JobRow> JobRepository::get(std::int64_t id) const {
  return detail::with_purpose("reading job " + std::to_string(id), [&]() -> std::optional<JobRow> {
    auto st = db_->prepare(select_jobs("WHERE id = ?"));
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_job(st);
  });
}

std::vector<JobRow> JobRepository::list(int limit, std::int64_t before_id) const {
  if (limit <= 0) throw DbError("job list limit must be positive, got " + std::to_string(limit));
  return detail::with_purpose("listing jobs", [&] {
    auto st = db_->prepare(select_jobs("WHERE (?1 <= 0 OR id < ?1) ORDER BY id DESC LIMIT ?2"));
    st.bind(1, before_id).bind(2, limit);
    std::vector<JobRow> out;
    while (st.step()) out.push_back(read_job(st));
    return out;
  });
}

std::optional<JobRow> JobRepository::next_queued(const std::string& station) const {
  return detail::with_purpose("finding the next queued job of station '" + station + "'",
                              [&]() -> std::optional<JobRow> {
                                auto st = db_->prepare(
                                    select_jobs("WHERE station = ? AND state = 'queued'"
                                                " ORDER BY priority DESC, id LIMIT 1"));
                                st.bind(1, station);
                                if (!st.step()) return std::nullopt;
                                return read_job(st);
                              });
}

std::optional<JobRow> JobRepository::claim_next(const std::string& station, const std::string& message) {
  return detail::with_purpose("starting the next queued job of station '" + station + "'",
                              [&]() -> std::optional<JobRow> {
                                auto st = db_->prepare(
                                    "UPDATE jobs SET revision = revision + 1, state = 'running', message = ?2,"
                                    " started_at_ms = CASE WHEN started_at_ms = 0 THEN ?3 ELSE started_at_ms END,"
                                    " finished_at_ms = 0"
                                    " WHERE id = (SELECT id FROM jobs WHERE station = ?1 AND state = 'queued'"
                                    "             ORDER BY priority DESC, id LIMIT 1) AND state = 'queued'"
                                    " RETURNING " + std::string(kJobColumns));
                                st.bind(1, station).bind(2, message).bind(3, detail::now_ms());
                                if (!st.step()) return std::nullopt;
                                JobRow j = read_job(st);
                                while (st.step()) {
                                }
                                return j;
                              });
}

bool JobRepository::transition(std::int64_t id, const std::string& from, const std::string& to,
                               const std::string& message) {
  if (from.empty() || to.empty()) throw DbError("a job transition needs both states");
  const std::string sql =
      "UPDATE jobs SET revision = revision + 1, state = ?3, message = ?4,"
      " progress = CASE WHEN ?3 = 'done' THEN 1.0 ELSE progress END,"
      " started_at_ms = CASE WHEN ?3 = 'running' AND started_at_ms = 0 THEN ?5 ELSE started_at_ms END,"
      " finished_at_ms = CASE WHEN ?3 IN " + std::string(kFinishedStates) + " THEN ?5"
      "   WHEN ?3 IN ('running', 'queued') THEN 0 ELSE finished_at_ms END"
      " WHERE id = ?1 AND state = ?2 RETURNING id";
  const auto ids = detail::with_purpose("moving job " + std::to_string(id) + " from '" + from + "' to '" + to + "'", [&] {
    auto st = db_->prepare(sql);
    st.bind(1, id).bind(2, from).bind(3, to).bind(4, message).bind(5, detail::now_ms());
    return returned_ids(st);
  });
  return !ids.empty();
}

int JobRepository::queued_count(const std::string& station) const {
  return detail::with_purpose("counting the queue of station '" + station + "'", [&] {
    auto st = db_->prepare("SELECT count(*) FROM jobs WHERE station = ? AND state = 'queued'");
    st.bind(1, station);
    st.step();
    return static_cast<int>(st.col_int(0));
  });
}

void JobRepository::set_state(std::int64_t id, const std::string& state, const std::string& message) {
  if (state.empty()) throw DbError("cannot set job " + std::to_string(id) + " to an empty state");
  // started_at: the first time the job runs (a resumed job keeps it).
  // finished_at: when it enters a finished state (kept when the state repeats);
  // cleared when it runs again after being interrupted.
  const std::string sql =
      "UPDATE jobs SET revision = revision + 1, state = ?2, message = ?3,"
      " started_at_ms = CASE WHEN ?2 = 'running' AND started_at_ms = 0 THEN ?4 ELSE started_at_ms END,"
      " finished_at_ms = CASE"
      "   WHEN ?2 IN " + std::string(kFinishedStates) +
      "     THEN CASE WHEN state = ?2 AND finished_at_ms <> 0 THEN finished_at_ms ELSE ?4 END"
      "   WHEN ?2 = 'running' THEN 0"
      "   ELSE finished_at_ms END"
      " WHERE id = ?1 RETURNING id";
  const auto ids = detail::with_purpose("setting job " + std::to_string(id) + " to '" + state + "'", [&] {
    auto st = db_->prepare(sql);
    st.bind(1, id).bind(2, state).bind(3, message).bind(4, detail::now_ms());
    return returned_ids(st);
  });
  if (ids.empty()) throw DbError("cannot set the state of job " + std::to_string(id) + ": no such job");
}

void JobRepository::set_progress(std::int64_t id, double progress, const std::string& message) {
  if (!(progress >= 0.0 && progress <= 1.0)) {
    throw DbError("progress of job " + std::to_string(id) + " must be within 0…1, got " + std::to_string(progress));
  }
  const auto ids = detail::with_purpose("setting the progress of job " + std::to_string(id), [&] {
    auto st = db_->prepare("UPDATE jobs SET revision = revision + 1, progress = ?2, message = ?3 WHERE id = ?1 RETURNING id");
    st.bind(1, id).bind(2, progress).bind(3, message);
    return returned_ids(st);
  });
  if (ids.empty()) throw DbError("cannot set the progress of job " + std::to_string(id) + ": no such job");
}

void JobRepository::add_deviation(std::int64_t id, const std::string& text) {
  const auto ids = detail::with_purpose("recording a deviation of job " + std::to_string(id), [&] {
    auto st = db_->prepare(
        "UPDATE jobs SET revision = revision + 1, request_json = json_insert(CASE WHEN json_type(request_json, '$.deviations') "
        "= 'array' THEN request_json ELSE json_set(request_json, '$.deviations', json('[]')) END, '$.deviations[#]', ?2) "
        "WHERE id = ?1 RETURNING id");
    st.bind(1, id).bind(2, text);
    return returned_ids(st);
  });
  if (ids.empty()) throw DbError("cannot record a deviation of job " + std::to_string(id) + ": no such job");
}

std::vector<std::int64_t> JobRepository::mark_running_interrupted() {
  auto ids = detail::with_purpose("marking jobs left running as interrupted", [&] {
    auto st = db_->prepare(
        "UPDATE jobs SET revision = revision + 1, state = 'interrupted', finished_at_ms = ?1, message = ?2"
        " WHERE state IN ('running', 'awaiting_operator', 'analysing') RETURNING id");
    st.bind(1, detail::now_ms())
        .bind(2, "interrupted: navcal stopped while the job was running; its data so far is kept — resume or close it");
    return returned_ids(st);
  });
  std::sort(ids.begin(), ids.end());  // RETURNING has no defined order
  return ids;
}

// ---- steps -----------------------------------------------------------------------

std::int64_t StepRepository::add(const StepRow& s) {
  const std::string what = "step " + std::to_string(s.seq) + " of job " + std::to_string(s.job_id);
  if (!std::isfinite(s.heading_deg) || !std::isfinite(s.rate_dps)) {
    throw DbError(what + ": heading_deg and rate_dps must be finite numbers");
  }
  if (s.t_end_ns < s.t_start_ns) throw DbError(what + ": the recording window ends before it starts");
  try {
    return detail::with_purpose("adding " + what, [&] {
      auto st = db_->prepare(
          "INSERT INTO job_steps (job_id, seq, item, kind, orientation, heading_deg, rate_dps,"
          " t_start_ns, t_end_ns, params_json, created_at_ms) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
      st.bind(1, s.job_id)
          .bind(2, s.seq)
          .bind(3, s.item)
          .bind(4, s.kind)
          .bind(5, s.orientation)
          .bind(6, s.heading_deg)
          .bind(7, s.rate_dps)
          .bind(8, s.t_start_ns)
          .bind(9, s.t_end_ns)
          .bind(10, s.params_json)
          .bind(11, detail::now_ms())
          .run();
      return db_->last_insert_id();
    });
  } catch (const DbError& e) {
    if (e.code() == SQLITE_CONSTRAINT_UNIQUE) throw DbError(what + " exists already (steps are append-only)", e.code());
    throw;
  }
}

std::vector<StepRow> StepRepository::for_job(std::int64_t job_id) const {
  return detail::with_purpose("reading the steps of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare(
        "SELECT id, job_id, seq, item, kind, orientation, heading_deg, rate_dps, t_start_ns, t_end_ns, params_json"
        " FROM job_steps WHERE job_id = ? ORDER BY seq");
    st.bind(1, job_id);
    std::vector<StepRow> out;
    while (st.step()) {
      StepRow s;
      s.id = st.col_int(0);
      s.job_id = st.col_int(1);
      s.seq = static_cast<int>(st.col_int(2));
      s.item = st.col_text(3);
      s.kind = st.col_text(4);
      s.orientation = st.col_text(5);
      s.heading_deg = st.col_double(6);
      s.rate_dps = st.col_double(7);
      s.t_start_ns = st.col_int(8);
      s.t_end_ns = st.col_int(9);
      s.params_json = st.col_text(10);
      out.push_back(std::move(s));
    }
    return out;
  });
}

}  // namespace navcal::db
