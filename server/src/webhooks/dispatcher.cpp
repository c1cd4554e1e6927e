#include "navcal/server/webhooks/dispatcher.hpp"

#include <sodium.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

#include "http_post.hpp"
#include "navcal/api/json_mapping.hpp"
#include "navcal/api/problem.hpp"
#include "navcal/db/webhooks.hpp"
#include "navcal/drivers/formats/json_text.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/version.hpp"
#include "navcal/server/webhooks/protocol.hpp"

namespace navcal::server::webhooks {

using nlohmann::json;
using namespace std::chrono_literals;

namespace {

/// Jobs whose last state is remembered; beyond this the oldest (lowest ids) are
/// forgotten, and their next change is reported with previous_state null.
constexpr std::size_t kMaxTrackedJobs = 50'000;
constexpr int kDueBatch = 32;
/// The sender looks at the database at least this often, whatever it expects.
constexpr auto kIdleRecheck = 60s;
/// After a database error, before trying again.
constexpr auto kErrorPause = 1s;

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string random_hex(std::size_t bytes) {
  std::string raw(bytes, '\0');
  randombytes_buf(raw.data(), raw.size());
  std::string hex(bytes * 2 + 1, '\0');
  sodium_bin2hex(hex.data(), hex.size(), reinterpret_cast<const unsigned char*>(raw.data()), raw.size());
  hex.pop_back();
  return hex;
}

/// A job seen in another state than before.
struct StateChange {
  json job;
  std::optional<std::string> previous_state;
  std::int64_t seen_at_ms = 0;
};

/// What the bus handler shares with the writing thread. Held by shared_ptr, so a
/// publish that copied the handler just before stop() still finds it alive.
struct Inbox {
  struct Seen {
    std::string state;
    std::int64_t revision = -1;
  };
  std::size_t max_queued = 0;
  std::mutex m;
  std::condition_variable cv;
  std::map<std::int64_t, Seen> last;  // by job id (ordered: the oldest are forgotten first)
  std::deque<StateChange> queue;
  bool closed = false;  // stop(): nothing new is taken
  std::uint64_t dropped = 0;

  /// The bus handler: compares, queues, returns. Never blocks on I/O.
  void on_message(const std::string& text) {
    // Cheap test first: most messages are live samples.
    if (text.find("\"job.updated\"") == std::string::npos) return;
    auto msg = drivers::formats::try_parse_json_text(text);
    if (!msg || !msg->is_object() || msg->value("type", "") != "job.updated") return;
    const auto job = msg->find("job");
    if (job == msg->end() || !job->is_object()) return;
    const auto id = job->find("id");
    const auto state = job->find("state");
    if (id == job->end() || !id->is_number_integer() || state == job->end() || !state->is_string()) return;
    const auto rev = job->find("revision");
    const std::int64_t revision = rev != job->end() && rev->is_number_integer() ? rev->get<std::int64_t>() : -1;

    std::lock_guard lk(m);
    if (closed) return;
    auto& seen = last[id->get<std::int64_t>()];
    const bool first = seen.state.empty();
    // Runners and requests publish from several threads: an older snapshot
    // arriving late must not look like a change back.
    if (!first && revision >= 0 && revision <= seen.revision) return;
    const std::string now_state = state->get<std::string>();
    std::optional<std::string> previous;
    if (!first) previous = seen.state;
    seen.revision = revision;
    if (!first && seen.state == now_state) return;
    seen.state = now_state;
    if (last.size() > kMaxTrackedJobs) last.erase(last.begin(), std::next(last.begin(), kMaxTrackedJobs / 2));
    if (queue.size() >= max_queued) {
      ++dropped;
      spdlog::error("webhooks: {} state changes are waiting to be written; job {} entering '{}' is dropped",
                    queue.size(), id->get<std::int64_t>(), now_state);
      return;
    }
    queue.push_back(StateChange{*job, std::move(previous), now_ms()});
    cv.notify_one();
  }
};

std::string event_id_for(const json& job) {
  const auto rev = job.find("revision");
  if (rev == job.end() || !rev->is_number_integer()) return "job-" + std::to_string(job["id"].get<std::int64_t>()) +
                                                            "-" + random_hex(8) + "-state_changed";
  return "job-" + std::to_string(job["id"].get<std::int64_t>()) + "-rev-" + std::to_string(rev->get<std::int64_t>()) +
         "-state_changed";
}

}  // namespace

std::vector<std::chrono::milliseconds> standard_retry_schedule() {
  return {0ms, 5s, 5min, 30min, 2h, 5h, 10h, 10h};
}

struct Dispatcher::Impl {
  std::shared_ptr<db::Database> db;
  EventBus& events;
  DispatcherConfig cfg;
  db::WebhookRepository repo;
  HttpPoster poster;
  std::shared_ptr<Inbox> inbox = std::make_shared<Inbox>();

  std::mutex m;  // guards what follows
  std::condition_variable send_cv;
  bool stopping = false;
  bool send_wake = false;
  bool started = false;
  std::uint64_t subscription = 0;
  std::thread writer, sender;

  Impl(std::shared_ptr<db::Database> d, EventBus& e, DispatcherConfig c)
      : db(std::move(d)), events(e), cfg(std::move(c)), repo(db) {
    inbox->max_queued = cfg.max_queued_events;
  }

  bool is_stopping() {
    std::lock_guard lk(m);
    return stopping;
  }

  void pause_after_error() {
    std::unique_lock lk(m);
    send_cv.wait_for(lk, kErrorPause, [&] { return stopping; });
  }

  /// Writes one state change as a delivery per receiving webhook. False after a
  /// database error (the change is kept and tried again).
  bool persist(const StateChange& c) noexcept {
    try {
      const json payload = {{"type", kJobStateChanged},
                            {"timestamp", api::iso8601_utc_from_unix_ms(c.seen_at_ms)},
                            {"data", {{"job", c.job}, {"previous_state", c.previous_state ? json(*c.previous_state) : json(nullptr)}}}};
      const int queued = repo.enqueue(event_id_for(c.job), std::string(kJobStateChanged), api::to_text(payload),
                                      now_ms() + cfg.retry_schedule.front().count());
      if (queued > 0)
        spdlog::debug("webhooks: job {} is {}: {} deliveries queued", c.job["id"].get<std::int64_t>(),
                      c.job["state"].get<std::string>(), queued);
      return true;
    } catch (const std::exception& e) {
      spdlog::error("webhooks: could not queue the state change of job {}: {}", c.job.value("id", std::int64_t{0}),
                    e.what());
      return false;
    }
  }

  void write_loop() {
    std::unique_lock lk(inbox->m);
    while (true) {
      inbox->cv.wait(lk, [&] { return inbox->closed || !inbox->queue.empty(); });
      if (inbox->queue.empty()) return;  // closed and nothing left to write
      StateChange c = std::move(inbox->queue.front());
      inbox->queue.pop_front();
      lk.unlock();
      const bool ok = persist(c);
      if (ok) {
        std::lock_guard slk(m);
        send_wake = true;
        send_cv.notify_one();
      }
      lk.lock();
      if (!ok && !inbox->closed) {
        inbox->queue.push_front(std::move(c));
        inbox->cv.wait_for(lk, kErrorPause, [&] { return inbox->closed; });
      }
    }
  }

  std::chrono::milliseconds retry_delay(int failed_attempt) const {
    const auto base = cfg.retry_schedule[static_cast<std::size_t>(failed_attempt)];
    const double u = static_cast<double>(randombytes_uniform(1'000'000)) / 1e6;
    return base + std::chrono::milliseconds(static_cast<std::int64_t>(static_cast<double>(base.count()) * cfg.jitter * u));
  }

  void attempt(const db::WebhookDeliveryRow& d) {
    const auto hook = repo.get(d.webhook_id);
    if (!hook || hook->revoked) return;  // revoking cancels its deliveries; this one just lost the race
    db::WebhookAttemptRow a;
    a.delivery_id = d.id;
    a.webhook_id = d.webhook_id;
    a.event_id = d.event_id;
    a.event_type = d.event_type;
    a.attempt = d.attempts + 1;
    a.attempted_at_ms = now_ms();

    PostResult r;
    const auto url = parse_http_url(hook->url);
    if (const auto* why = std::get_if<std::string>(&url)) {
      r.error = "the webhook's URL cannot be used: " + *why;
    } else {
      try {
        const std::int64_t ts = a.attempted_at_ms / 1000;
        r = poster.post(std::get<HttpUrl>(url),
                        {{"Content-Type", "application/json"},
                         {"User-Agent", "navcal/" + std::string(version())},
                         {"webhook-id", d.event_id},
                         {"webhook-timestamp", std::to_string(ts)},
                         {"webhook-signature", sign(hook->secret, d.event_id, ts, d.payload)}},
                        d.payload, cfg.request_timeout);
      } catch (const std::exception& e) {
        r.error = std::string("the message could not be signed or sent: ") + e.what();
      }
    }
    if (r.not_sent) return;  // stopping: nothing was attempted, the delivery stays due
    const bool delivered = r.error.empty() && r.status >= 200 && r.status <= 299;
    a.http_status = r.status;
    a.duration_ms = r.duration.count();
    if (!delivered) {
      a.error = !r.error.empty() ? r.error
                                 : "the receiver answered " + std::to_string(r.status) + " " +
                                       std::string(api::reason_phrase(r.status)) + "; only 2xx counts as delivered";
      if (r.interrupted)
        a.next_attempt_at_ms = now_ms();  // not the receiver's fault: again at the next start
      else if (static_cast<std::size_t>(a.attempt) < cfg.retry_schedule.size())
        a.next_attempt_at_ms = now_ms() + retry_delay(a.attempt).count();
    }
    if (!repo.record_attempt(a)) return;  // revoked meanwhile
    if (delivered)
      spdlog::info("webhooks: {} delivered to webhook {} (attempt {}, HTTP {})", d.event_id, d.webhook_id, a.attempt,
                   r.status);
    else if (a.next_attempt_at_ms > 0)
      spdlog::warn("webhooks: {} to webhook {}: attempt {} failed ({}); next attempt in {} ms", d.event_id,
                   d.webhook_id, a.attempt, a.error, a.next_attempt_at_ms - now_ms());
    else
      spdlog::error("webhooks: {} to webhook {}: attempt {} failed ({}); no attempts left, the delivery has failed",
                    d.event_id, d.webhook_id, a.attempt, a.error);
  }

  void send_loop() {
    while (!is_stopping()) {
      std::vector<db::WebhookDeliveryRow> due;
      std::optional<std::int64_t> next;
      try {
        due = repo.due(now_ms(), kDueBatch);
        for (const auto& d : due) {
          if (is_stopping()) return;
          attempt(d);
        }
        if (!due.empty()) continue;
        next = repo.next_due_at_ms();
      } catch (const std::exception& e) {
        spdlog::error("webhooks: the delivery queue could not be read or updated: {}", e.what());
        pause_after_error();
        continue;
      }
      std::unique_lock lk(m);
      auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(kIdleRecheck);
      if (next) wait = std::clamp(std::chrono::milliseconds(*next - now_ms()), 0ms, wait);
      send_cv.wait_for(lk, wait, [&] { return stopping || send_wake; });
      send_wake = false;
    }
  }
};

Dispatcher::Dispatcher(std::shared_ptr<db::Database> db, EventBus& events, DispatcherConfig config) {
  if (!db) throw std::invalid_argument("the webhook dispatcher needs an open database");
  if (config.retry_schedule.empty())
    throw std::invalid_argument("the webhook retry schedule needs at least one entry (the first attempt's delay)");
  for (const auto d : config.retry_schedule)
    if (d.count() < 0) throw std::invalid_argument("the webhook retry schedule's delays must not be negative");
  if (!(config.jitter >= 0 && config.jitter <= 1)) throw std::invalid_argument("the webhook retry jitter must be within 0…1");
  if (config.request_timeout.count() <= 0) throw std::invalid_argument("the webhook request timeout must be positive");
  if (config.max_queued_events == 0) throw std::invalid_argument("the webhook event queue needs room for one event");
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not initialise; check the installation of libsodium");
  impl_ = std::make_unique<Impl>(std::move(db), events, std::move(config));
}

Dispatcher::~Dispatcher() { stop(); }

void Dispatcher::start() {
  std::lock_guard lk(impl_->m);
  if (impl_->started) throw std::logic_error("the webhook dispatcher was already started");
  impl_->started = true;
  impl_->subscription = impl_->events.subscribe([inbox = impl_->inbox](const std::string& text) {
    try {
      inbox->on_message(text);
    } catch (const std::exception& e) {
      spdlog::error("webhooks: a job update could not be read: {}", e.what());
    }
  });
  impl_->writer = std::thread([this] { impl_->write_loop(); });
  impl_->sender = std::thread([this] { impl_->send_loop(); });
}

void Dispatcher::stop() noexcept {
  {
    std::lock_guard lk(impl_->m);
    if (!impl_->started || impl_->stopping) return;
    impl_->stopping = true;
    impl_->events.unsubscribe(impl_->subscription);
    impl_->send_cv.notify_all();
  }
  {
    std::lock_guard lk(impl_->inbox->m);
    impl_->inbox->closed = true;
    impl_->inbox->cv.notify_all();
  }
  impl_->poster.cancel();
  if (impl_->writer.joinable()) impl_->writer.join();  // writes what was queued first
  if (impl_->sender.joinable()) impl_->sender.join();
}

std::uint64_t Dispatcher::dropped_events() const {
  std::lock_guard lk(impl_->inbox->m);
  return impl_->inbox->dropped;
}

}  // namespace navcal::server::webhooks
