#pragma once
// A job's states and the transitions between them, as the engine enforces them
// (DESIGN "Jobs"): queued → running ⇄ awaiting_operator → analysing → in_review
// → approved → issued; failed, cancelled and interrupted on the way. The
// database stores the names; every change goes through a compare-and-set on the
// state it leaves (JobRepository::transition), so two threads cannot both move
// a job out of the same state (a cancel racing the runner's start).
#include <optional>
#include <string_view>

namespace navcal::server::jobs {

enum class JobState {
  Queued,
  Running,
  AwaitingOperator,
  Analysing,
  InReview,
  Approved,
  Issued,
  Done,
  Failed,
  Cancelled,
  Interrupted,
};

/// The wire and database name: "queued", "awaiting_operator", "in_review", …
std::string_view to_string(JobState s);
/// nullopt for a name that is no state.
std::optional<JobState> job_state_from(std::string_view name);

/// Whether the engine may move a job from `from` to `to`.
bool can_transition(JobState from, JobState to);

/// States with devices in use (a runner owns the job).
bool is_active(JobState s);
/// States in which nothing more happens to the job unless a person acts
/// (resume or close an interrupted job, sign a done one).
bool is_finished(JobState s);

}  // namespace navcal::server::jobs
