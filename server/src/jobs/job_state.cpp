#include "navcal/server/jobs/job_state.hpp"

#include <array>
#include <utility>

namespace navcal::server::jobs {
namespace {

constexpr std::array<std::pair<JobState, std::string_view>, 11> kNames{{
    {JobState::Queued, "queued"},
    {JobState::Running, "running"},
    {JobState::AwaitingOperator, "awaiting_operator"},
    {JobState::Analysing, "analysing"},
    {JobState::InReview, "in_review"},
    {JobState::Approved, "approved"},
    {JobState::Issued, "issued"},
    {JobState::Done, "done"},
    {JobState::Failed, "failed"},
    {JobState::Cancelled, "cancelled"},
    {JobState::Interrupted, "interrupted"},
}};

}  // namespace

std::string_view to_string(JobState s) {
  for (const auto& [state, name] : kNames)
    if (state == s) return name;
  return "unknown";
}

std::optional<JobState> job_state_from(std::string_view name) {
  for (const auto& [state, n] : kNames)
    if (n == name) return state;
  return std::nullopt;
}

bool can_transition(JobState from, JobState to) {
  using S = JobState;
  switch (from) {
    case S::Queued:  // started by its station's runner, or cancelled before
      return to == S::Running || to == S::Cancelled;
    case S::Running:
      return to == S::AwaitingOperator || to == S::Analysing || to == S::Done || to == S::Failed ||
             to == S::Cancelled || to == S::Interrupted;
    case S::AwaitingOperator:  // an answer lets it run on
      return to == S::Running || to == S::Failed || to == S::Cancelled || to == S::Interrupted;
    case S::Analysing:
      return to == S::Done || to == S::InReview || to == S::Failed || to == S::Interrupted;
    case S::Done:  // the performer submits it for review
      return to == S::InReview;
    case S::InReview:  // approved, or rejected back to the performer
      return to == S::Approved || to == S::Done;
    case S::Approved:
      return to == S::Issued;
    case S::Interrupted:  // resumed (queued again) or closed with a reason
      return to == S::Queued || to == S::Cancelled || to == S::Failed;
    case S::Issued:
    case S::Failed:
    case S::Cancelled:
      return false;
  }
  return false;
}

bool is_active(JobState s) {
  return s == JobState::Running || s == JobState::AwaitingOperator || s == JobState::Analysing;
}

bool is_finished(JobState s) {
  return s == JobState::Done || s == JobState::Failed || s == JobState::Cancelled || s == JobState::Interrupted ||
         s == JobState::Issued;
}

}  // namespace navcal::server::jobs
