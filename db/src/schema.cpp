#include "schema.hpp"

#include <array>

namespace navcal::db::detail {
namespace {

// v1. Conventions: times are Unix ms (…_at_ms) or GPS-epoch ns (…_ns);
// AUTOINCREMENT where an id is a public reference (jobs, blocks, results,
// audit seq) so that an id is never reused. Evidence tables (job_steps,
// imu_blocks, results, audit_log) refuse UPDATE and DELETE by trigger.
constexpr std::string_view kV1 = R"sql(
CREATE TABLE jobs (
  id             INTEGER PRIMARY KEY AUTOINCREMENT,
  station        TEXT    NOT NULL CHECK (station <> ''),
  state          TEXT    NOT NULL CHECK (state <> ''),
  progress       REAL    NOT NULL DEFAULT 0 CHECK (progress >= 0 AND progress <= 1),
  message        TEXT    NOT NULL DEFAULT '',
  request_json   TEXT    NOT NULL,
  created_by     TEXT    NOT NULL,
  created_at_ms  INTEGER NOT NULL,
  started_at_ms  INTEGER NOT NULL DEFAULT 0,
  finished_at_ms INTEGER NOT NULL DEFAULT 0
);
-- next_queued: oldest queued job of a station; mark_running_interrupted: by state.
CREATE INDEX jobs_station_state ON jobs (station, state, id);
CREATE INDEX jobs_state ON jobs (state);

CREATE TABLE job_steps (
  id           INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id       INTEGER NOT NULL REFERENCES jobs (id),
  seq          INTEGER NOT NULL,
  item         TEXT    NOT NULL,
  kind         TEXT    NOT NULL,
  orientation  TEXT    NOT NULL,
  heading_deg  REAL    NOT NULL,
  rate_dps     REAL    NOT NULL,
  t_start_ns   INTEGER NOT NULL,
  t_end_ns     INTEGER NOT NULL,
  params_json  TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  UNIQUE (job_id, seq)
);

-- One row per block of IMU samples of one stream, columnar payload (format in
-- repositories.hpp). t_first/t_last are the first and last samples' device
-- times in arrival order; t_min/t_max bound every sample of the block (they
-- differ from first/last only when device time steps backwards), and are what
-- a time-range read selects blocks by.
CREATE TABLE imu_blocks (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id        INTEGER NOT NULL REFERENCES jobs (id),
  stream        TEXT    NOT NULL CHECK (stream <> ''),
  seq           INTEGER NOT NULL CHECK (seq >= 0),
  t_first_ns    INTEGER NOT NULL,
  t_last_ns     INTEGER NOT NULL,
  t_min_ns      INTEGER NOT NULL,
  t_max_ns      INTEGER NOT NULL CHECK (t_max_ns >= t_min_ns),
  n             INTEGER NOT NULL CHECK (n > 0),
  payload       BLOB    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  UNIQUE (job_id, stream, seq)
);
CREATE INDEX imu_blocks_span ON imu_blocks (job_id, stream, t_max_ns);

CREATE TABLE results (
  id                INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id            INTEGER NOT NULL REFERENCES jobs (id),
  item              TEXT    NOT NULL,
  axis              TEXT    NOT NULL,
  quantity          TEXT    NOT NULL,
  value             REAL    NOT NULL,
  unit              TEXT    NOT NULL,
  expanded_u        REAL,             -- NULL: not stated
  coverage_k        REAL,             -- NULL: not stated
  estimator_version TEXT    NOT NULL,
  params_json       TEXT    NOT NULL,
  record_hash       TEXT    NOT NULL,
  budget_json       TEXT    NOT NULL,
  created_at_ms     INTEGER NOT NULL
);
CREATE INDEX results_job ON results (job_id, id);

CREATE TABLE users (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  username      TEXT    NOT NULL UNIQUE CHECK (username <> ''),
  password_hash TEXT    NOT NULL,
  role          TEXT    NOT NULL CHECK (role IN ('operator', 'reviewer', 'admin')),
  created_at_ms INTEGER NOT NULL
);

CREATE TABLE tokens (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  name          TEXT    NOT NULL,
  role          TEXT    NOT NULL CHECK (role <> ''),
  token_hash    TEXT    NOT NULL UNIQUE,
  created_at_ms INTEGER NOT NULL,
  revoked       INTEGER NOT NULL DEFAULT 0 CHECK (revoked IN (0, 1))
);

CREATE TABLE sessions (
  id_hash       TEXT    PRIMARY KEY,
  user_id       INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
  csrf_token    TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  expires_at_ms INTEGER NOT NULL
) WITHOUT ROWID;
CREATE INDEX sessions_expiry ON sessions (expires_at_ms);

CREATE TABLE settings (
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
) WITHOUT ROWID;

CREATE TABLE audit_log (
  seq       INTEGER PRIMARY KEY AUTOINCREMENT,
  time_ms   INTEGER NOT NULL,
  actor     TEXT    NOT NULL,
  action    TEXT    NOT NULL,
  detail    TEXT    NOT NULL,
  prev_hash TEXT    NOT NULL,
  hash      TEXT    NOT NULL
);

CREATE TRIGGER job_steps_append_only_update BEFORE UPDATE ON job_steps
BEGIN SELECT RAISE(ABORT, 'job_steps is append-only: a recorded step is never rewritten'); END;
CREATE TRIGGER job_steps_append_only_delete BEFORE DELETE ON job_steps
BEGIN SELECT RAISE(ABORT, 'job_steps is append-only: a recorded step is never deleted'); END;
CREATE TRIGGER imu_blocks_append_only_update BEFORE UPDATE ON imu_blocks
BEGIN SELECT RAISE(ABORT, 'imu_blocks is append-only: the raw record is never rewritten'); END;
CREATE TRIGGER imu_blocks_append_only_delete BEFORE DELETE ON imu_blocks
BEGIN SELECT RAISE(ABORT, 'imu_blocks is append-only: the raw record is never deleted'); END;
CREATE TRIGGER results_append_only_update BEFORE UPDATE ON results
BEGIN SELECT RAISE(ABORT, 'results is append-only: an amendment is a new result row'); END;
CREATE TRIGGER results_append_only_delete BEFORE DELETE ON results
BEGIN SELECT RAISE(ABORT, 'results is append-only: a result is never deleted'); END;
CREATE TRIGGER audit_log_append_only_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only: an entry is never rewritten'); END;
CREATE TRIGGER audit_log_append_only_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only: an entry is never deleted'); END;
)sql";

// v2. A job's priority (higher first, then first come first served) and the
// queue index that picks by it; a revision that every change of the row
// increments, so a client can tell an older snapshot of a job from a newer one.
constexpr std::string_view kV2 = R"sql(
ALTER TABLE jobs ADD COLUMN priority INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
CREATE INDEX jobs_queue ON jobs (station, state, priority DESC, id);
)sql";

// v3. The record holds navigation epochs and events besides IMU samples (the
// payload's first byte says which; see SampleStore); results say their run and
// hold time; the prompts a job puts to a person, and their answers.
constexpr std::string_view kV3 = R"sql(
ALTER TABLE results ADD COLUMN run INTEGER NOT NULL DEFAULT 0;
ALTER TABLE results ADD COLUMN after_s REAL;
CREATE TABLE prompts (
  job_id         INTEGER NOT NULL REFERENCES jobs (id),
  id             TEXT    NOT NULL CHECK (id <> ''),
  text           TEXT    NOT NULL,
  choices_json   TEXT    NOT NULL,
  asked_at_ms    INTEGER NOT NULL,
  answer         TEXT,
  remark         TEXT    NOT NULL DEFAULT '',
  answered_by    TEXT    NOT NULL DEFAULT '',
  answered_at_ms INTEGER NOT NULL DEFAULT 0,
  PRIMARY KEY (job_id, id)
);
CREATE TRIGGER prompts_answer_once BEFORE UPDATE ON prompts WHEN OLD.answer IS NOT NULL
BEGIN SELECT RAISE(ABORT, 'prompts: an answer is never rewritten'); END;
CREATE TRIGGER prompts_never_deleted BEFORE DELETE ON prompts
BEGIN SELECT RAISE(ABORT, 'prompts: a prompt is never deleted'); END;
)sql";

// v4. The registers: customers, their terminals (with the terminal's
// specification limits), and each station's standards with their due dates.
constexpr std::string_view kV4 = R"sql(
CREATE TABLE customers (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  name          TEXT    NOT NULL CHECK (name <> ''),
  address       TEXT    NOT NULL,
  created_by    TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE terminals (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  customer_id   INTEGER NOT NULL REFERENCES customers (id),
  maker         TEXT    NOT NULL CHECK (maker <> ''),
  model         TEXT    NOT NULL CHECK (model <> ''),
  serial        TEXT    NOT NULL CHECK (serial <> ''),
  limits_json   TEXT    NOT NULL DEFAULT '{}',
  created_by    TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL DEFAULT 0,
  UNIQUE (maker, model, serial)
);
CREATE TABLE standards (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  name          TEXT    NOT NULL CHECK (name <> ''),
  identity      TEXT    NOT NULL CHECK (identity <> ''),
  certificate   TEXT    NOT NULL,
  uncertainty   TEXT    NOT NULL,
  due           TEXT    NOT NULL CHECK (due GLOB '[0-9][0-9][0-9][0-9]-[0-9][0-9]-[0-9][0-9]'),
  station       TEXT    NOT NULL CHECK (station <> ''),
  created_by    TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX standards_station ON standards (station, id);
)sql";

// v5. Administration and the LIMS side: users can be revoked (their sessions
// end with it), tokens say when they were revoked; webhooks with their signing
// secrets, the deliveries queued for them (one per webhook and event, retried
// until delivered or given up) and the append-only log of every attempt;
// Idempotency-Key replays kept across restarts, per credential.
constexpr std::string_view kV5AdminWebhooksIdempotency = R"sql(
ALTER TABLE users ADD COLUMN revoked INTEGER NOT NULL DEFAULT 0 CHECK (revoked IN (0, 1));
ALTER TABLE users ADD COLUMN revoked_at_ms INTEGER NOT NULL DEFAULT 0;
ALTER TABLE tokens ADD COLUMN revoked_at_ms INTEGER NOT NULL DEFAULT 0;

CREATE TABLE webhooks (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  url           TEXT    NOT NULL CHECK (url <> ''),
  description   TEXT    NOT NULL DEFAULT '',
  events        TEXT    NOT NULL CHECK (events <> ''),  -- event types, separated by one space
  secret        TEXT    NOT NULL CHECK (substr(secret, 1, 6) = 'whsec_'),
  created_by    TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  revoked       INTEGER NOT NULL DEFAULT 0 CHECK (revoked IN (0, 1)),
  revoked_at_ms INTEGER NOT NULL DEFAULT 0
);

-- One row per webhook and event; payload is the exact body that is signed and sent.
CREATE TABLE webhook_deliveries (
  id                 INTEGER PRIMARY KEY AUTOINCREMENT,
  webhook_id         INTEGER NOT NULL REFERENCES webhooks (id),
  event_id           TEXT    NOT NULL CHECK (event_id <> ''),
  event_type         TEXT    NOT NULL CHECK (event_type <> ''),
  payload            TEXT    NOT NULL,
  state              TEXT    NOT NULL CHECK (state IN ('pending', 'delivered', 'failed', 'cancelled')),
  attempts           INTEGER NOT NULL DEFAULT 0 CHECK (attempts >= 0),
  next_attempt_at_ms INTEGER NOT NULL,
  created_at_ms      INTEGER NOT NULL,
  UNIQUE (webhook_id, event_id)
);
CREATE INDEX webhook_deliveries_due ON webhook_deliveries (state, next_attempt_at_ms);

CREATE TABLE webhook_attempts (
  id                 INTEGER PRIMARY KEY AUTOINCREMENT,
  delivery_id        INTEGER NOT NULL REFERENCES webhook_deliveries (id),
  webhook_id         INTEGER NOT NULL REFERENCES webhooks (id),
  event_id           TEXT    NOT NULL,
  event_type         TEXT    NOT NULL,
  attempt            INTEGER NOT NULL CHECK (attempt >= 1),
  attempted_at_ms    INTEGER NOT NULL,
  http_status        INTEGER,                     -- NULL: no HTTP response (error says why)
  error              TEXT    NOT NULL DEFAULT '',
  duration_ms        INTEGER NOT NULL CHECK (duration_ms >= 0),
  next_attempt_at_ms INTEGER NOT NULL DEFAULT 0,  -- 0: no further attempt
  UNIQUE (delivery_id, attempt)
);
CREATE INDEX webhook_attempts_by_webhook ON webhook_attempts (webhook_id, id);
CREATE TRIGGER webhook_attempts_append_only_update BEFORE UPDATE ON webhook_attempts
BEGIN SELECT RAISE(ABORT, 'webhook_attempts is append-only: an attempt is never rewritten'); END;
CREATE TRIGGER webhook_attempts_append_only_delete BEFORE DELETE ON webhook_attempts
BEGIN SELECT RAISE(ABORT, 'webhook_attempts is append-only: an attempt is never deleted'); END;

-- principal: "user:<id>" or "token:<id>"; request_hash: SHA-256 hex of the method,
-- path and canonical body; the response as first sent.
CREATE TABLE idempotency_keys (
  principal     TEXT    NOT NULL,
  key           TEXT    NOT NULL,
  request_hash  TEXT    NOT NULL,
  status        INTEGER NOT NULL,
  headers_json  TEXT    NOT NULL,
  body          TEXT    NOT NULL,
  created_at_ms INTEGER NOT NULL,
  PRIMARY KEY (principal, key)
) WITHOUT ROWID;
CREATE INDEX idempotency_keys_age ON idempotency_keys (created_at_ms);
)sql";

constexpr std::array kMigrations = {
    Migration{1, "jobs, steps, IMU record store, results, users/tokens/sessions, settings, audit log", kV1},
    Migration{2, "job priority, the per-station queue index, job revision", kV2},
    Migration{3, "navigation and event streams, result run and hold time, operator prompts", kV3},
    Migration{4, "registers: customers, terminals, standards", kV4},
    Migration{5, "user revocation, webhooks with their deliveries and attempts, persisted idempotency keys",
              kV5AdminWebhooksIdempotency},
};

}  // namespace

std::span<const Migration> migrations() { return kMigrations; }

}  // namespace navcal::db::detail
