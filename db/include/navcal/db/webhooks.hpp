#pragma once
// Webhook endpoints, the deliveries queued for them and the log of every
// delivery attempt (append-only). A delivery is one event for one webhook: it
// stays `pending` until an attempt succeeds (`delivered`), the retry schedule
// is used up (`failed`) or its webhook is revoked (`cancelled`). Times are Unix ms.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "navcal/db/database.hpp"

namespace navcal::db {

struct WebhookRow {
  std::int64_t id = 0;
  std::string url;                  ///< http://host[:port]/path
  std::string description;
  std::vector<std::string> events;  ///< event types it receives ("job.state_changed"); none is empty
  std::string secret;               ///< "whsec_…", needed in clear to sign
  std::string created_by;
  std::int64_t created_at_ms = 0;
  bool revoked = false;
  std::int64_t revoked_at_ms = 0;   ///< 0 while not revoked
};

struct WebhookDeliveryRow {
  std::int64_t id = 0;
  std::int64_t webhook_id = 0;
  std::string event_id;             ///< the webhook-id header: the same on every attempt
  std::string event_type;
  std::string payload;              ///< the body, exactly as signed and sent
  std::string state;                ///< pending, delivered, failed, cancelled
  int attempts = 0;                 ///< attempts made so far
  std::int64_t next_attempt_at_ms = 0;
  std::int64_t created_at_ms = 0;
};

struct WebhookAttemptRow {
  std::int64_t id = 0;
  std::int64_t delivery_id = 0;
  std::int64_t webhook_id = 0;
  std::string event_id;
  std::string event_type;
  int attempt = 0;                  ///< 1 for the first attempt of the delivery
  std::int64_t attempted_at_ms = 0;
  int http_status = 0;              ///< 0 when there was no HTTP response (see error)
  std::string error;                ///< "" when the receiver answered 2xx
  std::int64_t duration_ms = 0;
  std::int64_t next_attempt_at_ms = 0;  ///< when the next attempt is due; 0 when there is none
};

class WebhookRepository {
 public:
  explicit WebhookRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}

  /// Stores a new webhook (id, created_at_ms and the revocation fields are set
  /// here); returns it. Throws DbError for an empty url or events list, or an
  /// event type with a space.
  WebhookRow add(const WebhookRow& w);
  std::optional<WebhookRow> get(std::int64_t id) const;
  /// Newest first; `before_id` > 0 continues a page (cursor = last id seen).
  std::vector<WebhookRow> list(int limit, std::int64_t before_id = 0) const;

  enum class Revocation { revoked, not_found, already_revoked };
  /// Revokes the webhook and cancels its pending deliveries, in one transaction.
  Revocation revoke(std::int64_t id);

  /// Queues the event for every webhook that is not revoked and receives
  /// `event_type`, due at `due_at_ms`. An event already queued for a webhook
  /// (same event_id) is not queued again. Returns how many deliveries were added.
  int enqueue(const std::string& event_id, const std::string& event_type, const std::string& payload,
              std::int64_t due_at_ms);
  /// Pending deliveries of webhooks not revoked, due at `now_ms`, the longest due first.
  std::vector<WebhookDeliveryRow> due(std::int64_t now_ms, int limit) const;
  /// The earliest time such a delivery is due; nullopt when none is pending.
  std::optional<std::int64_t> next_due_at_ms() const;
  std::optional<WebhookDeliveryRow> delivery(std::int64_t id) const;

  /// Logs the attempt and moves its delivery on, in one transaction: `delivered`
  /// when error is empty, else `pending` again with the attempt's
  /// next_attempt_at_ms, or `failed` when that is 0. False (and nothing written)
  /// when the delivery is no longer pending (its webhook was revoked meanwhile).
  bool record_attempt(const WebhookAttemptRow& a);
  /// The webhook's attempts, newest first; `before_id` > 0 continues a page.
  std::vector<WebhookAttemptRow> attempts(std::int64_t webhook_id, int limit, std::int64_t before_id = 0) const;

 private:
  std::shared_ptr<Database> db_;
};

}  // namespace navcal::db
