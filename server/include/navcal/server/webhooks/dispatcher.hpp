#pragma once
// Sends the webhooks: watches the EventBus for job snapshots, turns each change of
// a job's state into a `job.state_changed` event, queues one delivery per
// webhook that receives it (in SQLite, so a restart continues them) and delivers
// them by HTTP POST with retries, logging every attempt.
//
// Threads: the EventBus handler only compares the snapshot with the last state
// seen and queues in memory (it never blocks on the database or the network);
// one thread writes queued events to the database, one sends. The payload is
//   {"type": "job.state_changed", "timestamp": ISO-8601 (when the change was seen),
//    "data": {"job": {…as GET /api/v1/jobs/{id}…}, "previous_state": "…" | null}}
// with previous_state null for a job first seen since the dispatcher started.
// The event id is "job-<id>-rev-<revision>-state_changed": the same change seen
// again after a restart is not queued twice.
#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

namespace navcal::db { class Database; }

namespace navcal::server {
class EventBus;
}  // namespace navcal::server

namespace navcal::server::webhooks {

/// Standard Webhooks' example schedule, cut at eight attempts: immediately, then
/// 5 s, 5 min, 30 min, 2 h, 5 h, 10 h and 10 h after each failure (about 28 h in all).
std::vector<std::chrono::milliseconds> standard_retry_schedule();

struct DispatcherConfig {
  /// The delay before each attempt: entry 0 after the event, entry n after the
  /// failure of attempt n. Its length is the number of attempts; ≥ 1 entry, none negative.
  std::vector<std::chrono::milliseconds> retry_schedule = standard_retry_schedule();
  /// Each retry's delay is lengthened by a random fraction of it in [0, jitter)
  /// (0…1), so receivers that failed together are not retried together.
  double jitter = 0.1;
  /// For one whole attempt: resolving, connecting, sending, reading the answer.
  std::chrono::milliseconds request_timeout{15'000};
  /// State changes waiting to be written; beyond this new ones are dropped (and logged).
  std::size_t max_queued_events = 10'000;
};

class Dispatcher {
 public:
  /// Throws std::invalid_argument for a config outside the ranges above. The
  /// database and the bus must outlive the dispatcher.
  Dispatcher(std::shared_ptr<db::Database> db, EventBus& events, DispatcherConfig config = {});
  ~Dispatcher();  ///< stop()s
  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;

  /// Subscribes to the bus and starts the two threads; deliveries left pending by
  /// an earlier run are sent when due. Throws std::logic_error when already started.
  void start();
  /// Unsubscribes, writes what is still queued, cuts the attempt under way short
  /// (it is logged as interrupted and retried at the next start) and joins the
  /// threads. Idempotent.
  void stop() noexcept;

  /// State changes dropped because the queue was full (since construction).
  std::uint64_t dropped_events() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::server::webhooks
