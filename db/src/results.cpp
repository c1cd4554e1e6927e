// ResultRepository: calibration results, append-only; an amendment is a new row.
#include <cmath>
#include <limits>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

// SQLite has no NaN (binding one stores NULL), so "not stated" is NULL both ways.
void bind_optional(Statement& st, int i, double v) {
  if (std::isnan(v)) {
    st.bind_null(i);
  } else {
    st.bind(i, v);
  }
}

double col_optional(const Statement& st, int i) {
  return st.col_is_null(i) ? std::numeric_limits<double>::quiet_NaN() : st.col_double(i);
}

std::string label(const ResultRow& r) {
  return r.item + (r.axis.empty() ? "" : "/" + r.axis) + "/" + r.quantity;
}

}  // namespace

void ResultRepository::add(const std::vector<ResultRow>& rows) {
  for (const auto& r : rows) {
    if (std::isnan(r.value)) {
      throw DbError("result " + label(r) + " of job " + std::to_string(r.job_id) +
                    " has no value (NaN); a result must be a number");
    }
  }
  if (rows.empty()) return;
  Database::Transaction tx(*db_);
  auto st = db_->prepare(
      "INSERT INTO results (job_id, item, axis, quantity, value, unit, expanded_u, coverage_k, estimator_version,"
      " params_json, record_hash, budget_json, created_at_ms, run, after_s)"
      " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  const std::int64_t now = detail::now_ms();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    detail::with_purpose("storing result " + std::to_string(i + 1) + " of " + std::to_string(rows.size()) + " (" +
                             label(r) + ") for job " + std::to_string(r.job_id),
                         [&] {
                           st.bind(1, r.job_id)
                               .bind(2, r.item)
                               .bind(3, r.axis)
                               .bind(4, r.quantity)
                               .bind(5, r.value)
                               .bind(6, r.unit);
                           bind_optional(st, 7, r.U);
                           bind_optional(st, 8, r.k);
                           st.bind(9, r.estimator_version)
                               .bind(10, r.params_json)
                               .bind(11, r.record_hash)
                               .bind(12, r.budget_json)
                               .bind(13, now)
                               .bind(14, r.run);
                           bind_optional(st, 15, r.after_s);
                           st.run();
                         });
  }
  tx.commit();
}

std::vector<ResultRow> ResultRepository::for_job(std::int64_t job_id) const {
  return detail::with_purpose("reading the results of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare(
        "SELECT id, job_id, item, axis, quantity, value, unit, expanded_u, coverage_k, estimator_version,"
        " params_json, record_hash, budget_json, run, after_s FROM results WHERE job_id = ? ORDER BY id");
    st.bind(1, job_id);
    std::vector<ResultRow> out;
    while (st.step()) {
      ResultRow r;
      r.id = st.col_int(0);
      r.job_id = st.col_int(1);
      r.item = st.col_text(2);
      r.axis = st.col_text(3);
      r.quantity = st.col_text(4);
      r.value = st.col_double(5);
      r.unit = st.col_text(6);
      r.U = col_optional(st, 7);
      r.k = col_optional(st, 8);
      r.estimator_version = st.col_text(9);
      r.params_json = st.col_text(10);
      r.record_hash = st.col_text(11);
      r.budget_json = st.col_text(12);
      r.run = static_cast<int>(st.col_int(13));
      r.after_s = col_optional(st, 14);
      out.push_back(std::move(r));
    }
    return out;
  });
}

}  // namespace navcal::db
