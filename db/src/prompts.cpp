// PromptRepository: the questions a job puts to a person and their answers.
// An answer is written once (a trigger refuses a second).
#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

PromptRow read_row(const Statement& st) {
  PromptRow p;
  p.job_id = st.col_int(0);
  p.id = st.col_text(1);
  p.text = st.col_text(2);
  p.choices_json = st.col_text(3);
  p.asked_at_ms = st.col_int(4);
  p.answered = !st.col_is_null(5);
  if (p.answered) p.answer = st.col_text(5);
  p.remark = st.col_text(6);
  p.answered_by = st.col_text(7);
  p.answered_at_ms = st.col_int(8);
  return p;
}

constexpr const char* kColumns =
    "SELECT job_id, id, text, choices_json, asked_at_ms, answer, remark, answered_by, answered_at_ms FROM prompts";

}  // namespace

void PromptRepository::ask(const PromptRow& p) {
  detail::with_purpose("asking prompt '" + p.id + "' of job " + std::to_string(p.job_id), [&] {
    auto st = db_->prepare(
        "INSERT INTO prompts (job_id, id, text, choices_json, asked_at_ms) VALUES (?, ?, ?, ?, ?)"
        " ON CONFLICT (job_id, id) DO NOTHING");
    st.bind(1, p.job_id).bind(2, p.id).bind(3, p.text).bind(4, p.choices_json).bind(5, detail::now_ms()).run();
  });
}

std::vector<PromptRow> PromptRepository::for_job(std::int64_t job_id) const {
  return detail::with_purpose("reading the prompts of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare(std::string(kColumns) + " WHERE job_id = ? ORDER BY asked_at_ms, rowid");
    st.bind(1, job_id);
    std::vector<PromptRow> out;
    while (st.step()) out.push_back(read_row(st));
    return out;
  });
}

std::optional<PromptRow> PromptRepository::get(std::int64_t job_id, const std::string& id) const {
  return detail::with_purpose("reading prompt '" + id + "' of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare(std::string(kColumns) + " WHERE job_id = ? AND id = ?");
    st.bind(1, job_id).bind(2, id);
    std::optional<PromptRow> out;
    if (st.step()) out = read_row(st);
    return out;
  });
}

bool PromptRepository::answer(std::int64_t job_id, const std::string& id, const std::string& answer,
                              const std::string& remark, const std::string& by) {
  return detail::with_purpose("answering prompt '" + id + "' of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare(
        "UPDATE prompts SET answer = ?, remark = ?, answered_by = ?, answered_at_ms = ?"
        " WHERE job_id = ? AND id = ? AND answer IS NULL RETURNING id");
    st.bind(1, answer).bind(2, remark).bind(3, by).bind(4, detail::now_ms()).bind(5, job_id).bind(6, id);
    return st.step();
  });
}

}  // namespace navcal::db
