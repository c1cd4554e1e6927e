// WebhookRepository: endpoints, queued deliveries, the attempt log.
#include "navcal/db/webhooks.hpp"

#include <algorithm>

#include "detail.hpp"

namespace navcal::db {
namespace {

constexpr std::string_view kWebhookColumns =
    "id, url, description, events, secret, created_by, created_at_ms, revoked, revoked_at_ms";
constexpr std::string_view kDeliveryColumns =
    "id, webhook_id, event_id, event_type, payload, state, attempts, next_attempt_at_ms, created_at_ms";
constexpr std::string_view kAttemptColumns =
    "id, delivery_id, webhook_id, event_id, event_type, attempt, attempted_at_ms, http_status, error, duration_ms, "
    "next_attempt_at_ms";

std::vector<std::string> split_events(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start < text.size()) {
    const auto end = std::min(text.find(' ', start), text.size());
    if (end > start) out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

std::string join_events(const std::vector<std::string>& events) {
  std::string out;
  for (const auto& e : events) out += (out.empty() ? "" : " ") + e;
  return out;
}

WebhookRow read_webhook(const Statement& st) {
  return WebhookRow{st.col_int(0),  st.col_text(1), st.col_text(2),      split_events(st.col_text(3)), st.col_text(4),
                    st.col_text(5), st.col_int(6),  st.col_int(7) != 0, st.col_int(8)};
}

WebhookDeliveryRow read_delivery(const Statement& st) {
  return WebhookDeliveryRow{st.col_int(0),  st.col_int(1),
                            st.col_text(2), st.col_text(3),
                            st.col_text(4), st.col_text(5),
                            static_cast<int>(st.col_int(6)), st.col_int(7),
                            st.col_int(8)};
}

WebhookAttemptRow read_attempt(const Statement& st) {
  WebhookAttemptRow a;
  a.id = st.col_int(0);
  a.delivery_id = st.col_int(1);
  a.webhook_id = st.col_int(2);
  a.event_id = st.col_text(3);
  a.event_type = st.col_text(4);
  a.attempt = static_cast<int>(st.col_int(5));
  a.attempted_at_ms = st.col_int(6);
  a.http_status = st.col_is_null(7) ? 0 : static_cast<int>(st.col_int(7));
  a.error = st.col_text(8);
  a.duration_ms = st.col_int(9);
  a.next_attempt_at_ms = st.col_int(10);
  return a;
}

}  // namespace

WebhookRow WebhookRepository::add(const WebhookRow& w) {
  if (w.url.empty()) throw DbError("cannot add a webhook without a URL");
  if (w.events.empty()) throw DbError("cannot add webhook " + w.url + " without event types");
  for (const auto& e : w.events)
    if (e.empty() || e.find(' ') != std::string::npos)
      throw DbError("cannot add webhook " + w.url + ": event type '" + e + "' is empty or has a space");
  return detail::with_purpose("adding webhook " + w.url, [&] {
    WebhookRow out = w;
    out.created_at_ms = detail::now_ms();
    out.revoked = false;
    out.revoked_at_ms = 0;
    auto st = db_->prepare(
        "INSERT INTO webhooks (url, description, events, secret, created_by, created_at_ms) VALUES (?, ?, ?, ?, ?, ?)");
    st.bind(1, w.url).bind(2, w.description).bind(3, join_events(w.events)).bind(4, w.secret).bind(5, w.created_by);
    st.bind(6, out.created_at_ms).run();
    out.id = db_->last_insert_id();
    return out;
  });
}

std::optional<WebhookRow> WebhookRepository::get(std::int64_t id) const {
  return detail::with_purpose("looking up webhook " + std::to_string(id), [&]() -> std::optional<WebhookRow> {
    auto st = db_->prepare(detail::select_from(kWebhookColumns, "webhooks", "WHERE id = ?"));
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return read_webhook(st);
  });
}

std::vector<WebhookRow> WebhookRepository::list(int limit, std::int64_t before_id) const {
  return detail::with_purpose("listing webhooks", [&] {
    return detail::newest_first(*db_, kWebhookColumns, "webhooks", limit, before_id, read_webhook);
  });
}

WebhookRepository::Revocation WebhookRepository::revoke(std::int64_t id) {
  return detail::with_purpose("revoking webhook " + std::to_string(id), [&] {
    Database::Transaction tx(*db_);
    const auto w = get(id);
    if (!w) return Revocation::not_found;
    if (w->revoked) return Revocation::already_revoked;
    auto st = db_->prepare("UPDATE webhooks SET revoked = 1, revoked_at_ms = ? WHERE id = ?");
    st.bind(1, detail::now_ms()).bind(2, id).run();
    auto cancel = db_->prepare("UPDATE webhook_deliveries SET state = 'cancelled' WHERE webhook_id = ? AND state = 'pending'");
    cancel.bind(1, id).run();
    tx.commit();
    return Revocation::revoked;
  });
}

int WebhookRepository::enqueue(const std::string& event_id, const std::string& event_type,
                               const std::string& payload, std::int64_t due_at_ms) {
  return detail::with_purpose("queueing event " + event_id + " for the webhooks", [&] {
    Database::Transaction tx(*db_);
    std::vector<std::int64_t> receivers;
    {
      auto st = db_->prepare("SELECT id, events FROM webhooks WHERE revoked = 0 ORDER BY id");
      while (st.step()) {
        const auto events = split_events(st.col_text(1));
        if (std::find(events.begin(), events.end(), event_type) != events.end()) receivers.push_back(st.col_int(0));
      }
    }
    int added = 0;
    const std::int64_t now = detail::now_ms();
    auto ins = db_->prepare(
        "INSERT INTO webhook_deliveries (webhook_id, event_id, event_type, payload, state, next_attempt_at_ms, "
        "created_at_ms) VALUES (?, ?, ?, ?, 'pending', ?, ?) ON CONFLICT (webhook_id, event_id) DO NOTHING "
        "RETURNING id");
    for (const auto id : receivers) {
      ins.bind(1, id).bind(2, event_id).bind(3, event_type).bind(4, payload).bind(5, due_at_ms).bind(6, now);
      while (ins.step()) ++added;
      ins.reset();
    }
    tx.commit();
    return added;
  });
}

std::vector<WebhookDeliveryRow> WebhookRepository::due(std::int64_t now_ms, int limit) const {
  return detail::with_purpose("reading the webhook deliveries that are due", [&] {
    // Only for webhooks not revoked: revoking cancels their deliveries, and a
    // delivery left pending for one by other means must not be due forever.
    auto st = db_->prepare(detail::select_from(
        kDeliveryColumns, "webhook_deliveries",
        "WHERE state = 'pending' AND next_attempt_at_ms <= ? "
        "AND webhook_id IN (SELECT id FROM webhooks WHERE revoked = 0) ORDER BY next_attempt_at_ms, id LIMIT ?"));
    st.bind(1, now_ms).bind(2, limit);
    std::vector<WebhookDeliveryRow> out;
    while (st.step()) out.push_back(read_delivery(st));
    return out;
  });
}

std::optional<std::int64_t> WebhookRepository::next_due_at_ms() const {
  return detail::with_purpose("reading when the next webhook delivery is due", [&]() -> std::optional<std::int64_t> {
    auto st = db_->prepare(
        "SELECT MIN(next_attempt_at_ms) FROM webhook_deliveries WHERE state = 'pending' "
        "AND webhook_id IN (SELECT id FROM webhooks WHERE revoked = 0)");
    if (!st.step() || st.col_is_null(0)) return std::nullopt;
    return st.col_int(0);
  });
}

std::optional<WebhookDeliveryRow> WebhookRepository::delivery(std::int64_t id) const {
  return detail::with_purpose("looking up webhook delivery " + std::to_string(id),
                              [&]() -> std::optional<WebhookDeliveryRow> {
                                auto st = db_->prepare(detail::select_from(kDeliveryColumns, "webhook_deliveries", "WHERE id = ?"));
                                st.bind(1, id);
                                if (!st.step()) return std::nullopt;
                                return read_delivery(st);
                              });
}

bool WebhookRepository::record_attempt(const WebhookAttemptRow& a) {
  return detail::with_purpose("logging attempt " + std::to_string(a.attempt) + " of webhook delivery " +
                                  std::to_string(a.delivery_id),
                              [&] {
    Database::Transaction tx(*db_);
    const char* state = a.error.empty() ? "delivered" : (a.next_attempt_at_ms > 0 ? "pending" : "failed");
    auto upd = db_->prepare(
        "UPDATE webhook_deliveries SET state = ?, attempts = ?, next_attempt_at_ms = ? "
        "WHERE id = ? AND state = 'pending' RETURNING id");
    upd.bind(1, state).bind(2, a.attempt).bind(3, a.next_attempt_at_ms).bind(4, a.delivery_id);
    bool moved = false;
    while (upd.step()) moved = true;
    if (!moved) return false;
    auto ins = db_->prepare(
        "INSERT INTO webhook_attempts (delivery_id, webhook_id, event_id, event_type, attempt, attempted_at_ms, "
        "http_status, error, duration_ms, next_attempt_at_ms) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    ins.bind(1, a.delivery_id).bind(2, a.webhook_id).bind(3, a.event_id).bind(4, a.event_type).bind(5, a.attempt);
    ins.bind(6, a.attempted_at_ms);
    if (a.http_status > 0) ins.bind(7, a.http_status);
    else ins.bind_null(7);
    ins.bind(8, a.error).bind(9, std::max<std::int64_t>(0, a.duration_ms)).bind(10, a.next_attempt_at_ms).run();
    tx.commit();
    return true;
  });
}

std::vector<WebhookAttemptRow> WebhookRepository::attempts(std::int64_t webhook_id, int limit,
                                                           std::int64_t before_id) const {
  return detail::with_purpose("listing the delivery attempts of webhook " + std::to_string(webhook_id), [&] {
    auto st = db_->prepare(detail::select_from(kAttemptColumns, "webhook_attempts",
                                       "WHERE webhook_id = ?1 AND (?2 <= 0 OR id < ?2) ORDER BY id DESC LIMIT ?3"));
    st.bind(1, webhook_id).bind(2, before_id).bind(3, limit);
    std::vector<WebhookAttemptRow> out;
    while (st.step()) out.push_back(read_attempt(st));
    return out;
  });
}

}  // namespace navcal::db
