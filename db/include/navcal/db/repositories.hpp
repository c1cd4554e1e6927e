#pragma once
// Repositories over the schema. Job state and results are written with
// synchronous=FULL; nothing that is evidence (samples, results, audit) is
// updated in place.
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "navcal/core/imu_sample.hpp"
#include "navcal/core/nav_epoch.hpp"
#include "navcal/db/database.hpp"

namespace navcal::db {

// ---- jobs -------------------------------------------------------------------
struct JobRow {
  std::int64_t id = 0;
  std::string station;
  std::string state;          ///< queued, running, done, failed, cancelled, interrupted
  double progress = 0;        ///< 0…1
  std::string message;        ///< what the job is doing now, or why it failed
  std::string request_json;   ///< the request as accepted (normalised, defaults filled)
  std::string created_by;
  std::int64_t created_at_ms = 0;   ///< Unix ms
  std::int64_t started_at_ms = 0;   ///< 0 until started
  std::int64_t finished_at_ms = 0;  ///< 0 until finished
  int priority = 0;                 ///< higher runs first; equal priorities first come first served
  std::int64_t revision = 0;        ///< incremented by every change of the row (state, progress, message)
};

class JobRepository {
 public:
  explicit JobRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  std::int64_t create(const std::string& station, const std::string& request_json, const std::string& created_by,
                      int priority = 0);
  std::optional<JobRow> get(std::int64_t id) const;
  /// Newest first; `before_id` > 0 continues a page (cursor = last id seen).
  std::vector<JobRow> list(int limit, std::int64_t before_id = 0) const;
  /// The job a station runs next: highest priority, then oldest; nullopt when none is queued.
  std::optional<JobRow> next_queued(const std::string& station) const;
  /// Takes the station's next queued job and marks it running in one statement,
  /// so a cancel that lands at the same moment either cancels it before it is
  /// taken or finds it running; it can never be cancelled and then started.
  std::optional<JobRow> claim_next(const std::string& station, const std::string& message);
  /// Compare-and-set: moves the job to `to` only if it is in `from`. False when
  /// it was not (another thread moved it first, or there is no such job).
  /// Reaching `done` sets the progress to 1 in the same statement.
  bool transition(std::int64_t id, const std::string& from, const std::string& to, const std::string& message);
  /// Queued jobs of a station, in the order they will run.
  int queued_count(const std::string& station) const;
  void set_state(std::int64_t id, const std::string& state, const std::string& message);
  void set_progress(std::int64_t id, double progress, const std::string& message);
  /// Appends a deviation from the specification that arose while the job ran
  /// (an environment hold) to the stored request's "deviations"; DbError for
  /// an unknown job.
  void add_deviation(std::int64_t id, const std::string& text);
  /// At start-up: every job a runner held (`running`, `awaiting_operator`,
  /// `analysing`) becomes `interrupted` (returns their ids).
  std::vector<std::int64_t> mark_running_interrupted();

 private:
  std::shared_ptr<Database> db_;
};

// ---- procedure steps ----------------------------------------------------------
struct StepRow {
  std::int64_t id = 0;
  std::int64_t job_id = 0;
  int seq = 0;                    ///< order within the job
  std::string item;               ///< "scale_factor", …
  std::string kind;               ///< "rate", "four_position", "six_position", "static"
  std::string orientation;        ///< "+x" … "-z"
  double heading_deg = 0;         ///< table azimuth
  double rate_dps = 0;            ///< table rate about the vertical
  core::GpsTimeNs t_start_ns = 0; ///< recording window by device time tags
  core::GpsTimeNs t_end_ns = 0;
  std::string params_json;        ///< turns, settling, …
};

class StepRepository {
 public:
  explicit StepRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  std::int64_t add(const StepRow& s);
  std::vector<StepRow> for_job(std::int64_t job_id) const;

 private:
  std::shared_ptr<Database> db_;
};

// ---- raw samples (the technical record; append-only) ---------------------------
/// Blocks of IMU samples stored columnar per stream; each block keeps its time span.
class SampleStore {
 public:
  explicit SampleStore(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  /// Appends one block (samples in arrival order). Returns the block id.
  std::int64_t append_imu(std::int64_t job_id, const std::string& stream, std::span<const core::ImuSample> block);
  /// Samples whose device time is in [t0, t1], in stored order. Throws DbError
  /// for a stream that holds another kind of data (navigation epochs, events).
  std::vector<core::ImuSample> read_imu(std::int64_t job_id, const std::string& stream,
                                        core::GpsTimeNs t0, core::GpsTimeNs t1) const;
  std::int64_t count_imu(std::int64_t job_id, const std::string& stream) const;

  /// Appends one block of navigation epochs (payload format 2). Returns the block id.
  std::int64_t append_nav(std::int64_t job_id, const std::string& stream, std::span<const core::NavEpoch> block);
  /// Epochs whose time tag is in [t0, t1], in stored order (throws DbError for
  /// a stream of another kind).
  std::vector<core::NavEpoch> read_nav(std::int64_t job_id, const std::string& stream, core::GpsTimeNs t0,
                                       core::GpsTimeNs t1) const;

  /// One event of an `operator` or `environment` stream: a time tag and a JSON
  /// object (what was asked and answered, what was measured).
  struct Event {
    core::GpsTimeNs t_ns = 0;
    std::string json;
  };
  /// Appends one block of events (payload format 3). Returns the block id.
  std::int64_t append_events(std::int64_t job_id, const std::string& stream, std::span<const Event> block);
  /// Every event of the stream, in stored order.
  std::vector<Event> read_events(std::int64_t job_id, const std::string& stream) const;
  /// Samples, epochs or events of one stream.
  std::int64_t count(std::int64_t job_id, const std::string& stream) const;
  /// SHA-256 (hex) over every block of the job's record in order: ties results to data.
  ///
  /// Recomputable by a third party from the imu_blocks table alone:
  ///   SHA-256 over the concatenation, for each block of the job ordered by
  ///   stream (bytewise, SQLite's BINARY collation) then seq ascending, of
  ///     u32 LE  byte length of the stream name
  ///     bytes   stream name (UTF-8, no terminator)
  ///     i64 LE  seq (0 for a stream's first block, then 1, 2, …)
  ///     u64 LE  byte length of the payload
  ///     bytes   payload, exactly as stored
  ///   printed as 64 lowercase hex digits. A job without blocks hashes the empty
  ///   input (e3b0c442…b855).
  ///
  /// Payload, format 1 (all little-endian, n = number of samples = (bytes − 1) / 80):
  ///   u8 format version (1), then the columns in this order, n values each:
  ///   i64 device_time_ns, i64 host_steady_ns, i64 host_system_ns,
  ///   f64 gyro x, f64 gyro y, f64 gyro z [rad/s], f64 accel x, y, z [m/s²],
  ///   f64 temperature [°C]; f64 = IEEE-754 binary64 bit pattern (NaN kept as stored).
  ///
  /// Payload, format 2 (navigation epochs, n = (bytes − 1) / 120), columns of n values:
  ///   i64 t_ns, i64 host_steady_ns, i64 host_system_ns, f64 lat [rad], f64 lon [rad],
  ///   f64 height [m], f64 v_east, v_north, v_up [m/s], f64 heading, pitch, roll [rad],
  ///   f64 pdop, i64 satellites (−1: not given), i64 solution (core::NavSolution's value).
  ///
  /// Payload, format 3 (events), n events one after another:
  ///   i64 t_ns, u32 byte length, that many bytes of UTF-8 JSON text.
  std::string record_hash(std::int64_t job_id) const;

  /// What a stream holds, by its blocks' payload format.
  enum class StreamKind : std::uint8_t { Imu = 1, Nav = 2, Events = 3 };
  /// One stream of a job's record: its sample count and kind.
  struct StreamSummary {
    std::string name;
    std::int64_t count = 0;
    StreamKind kind = StreamKind::Imu;  ///< from its first block (read_* refuse a stream of another kind)
  };
  /// The record's SHA-256 (record_hash) and each stream's: record_hash's layout
  /// over that stream's blocks alone. One pass over every payload.
  struct RecordDigest {
    struct Stream {
      std::string name;
      std::string sha256;
    };
    std::string record_sha256;
    std::vector<Stream> streams;  ///< by name
  };
  RecordDigest digest(std::int64_t job_id) const;
  /// How far a job's record reaches: its block count and its last block's id.
  /// Blocks are only ever appended, so an equal extent means the same record
  /// (and the same digest) without reading a payload.
  struct RecordExtent {
    std::int64_t blocks = 0;
    std::int64_t last_block_id = 0;
    bool operator==(const RecordExtent&) const = default;
  };
  RecordExtent extent(std::int64_t job_id) const;
  /// The latest device time tag of any sample of any job (0 for an empty store).
  core::GpsTimeNs latest_time_ns() const;
  /// The latest time tag of one stream of a job (0 when it has none): what a
  /// new recording on it must follow.
  core::GpsTimeNs latest_time_ns(std::int64_t job_id, const std::string& stream) const;
  /// Every stream the job has recorded, by name: counts from the blocks' rows,
  /// kinds from each stream's first block; no other payload is read.
  std::vector<StreamSummary> streams(std::int64_t job_id) const;

 private:
  std::int64_t append_block(std::int64_t job_id, const std::string& stream, const std::string& what,
                            core::GpsTimeNs t_first, core::GpsTimeNs t_last, core::GpsTimeNs t_min, core::GpsTimeNs t_max,
                            std::int64_t n, const std::vector<std::uint8_t>& payload);
  std::shared_ptr<Database> db_;
};

// ---- operator prompts -----------------------------------------------------------------
/// A question a job puts to a person (an appearance check line, a re-mount on a
/// real station); the job waits in `awaiting_operator` until it is answered.
struct PromptRow {
  std::int64_t job_id = 0;
  std::string id;            ///< unique within the job ("appearance.case", "mount.3")
  std::string text;
  std::string choices_json;  ///< JSON array of the allowed answers (["pass", "fail"])
  std::int64_t asked_at_ms = 0;
  bool answered = false;
  std::string answer, remark, answered_by;
  std::int64_t answered_at_ms = 0;
};

class PromptRepository {
 public:
  explicit PromptRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  /// Asks (no-op when the job already has a prompt of that id: a resumed job asks again only what is unanswered).
  void ask(const PromptRow& p);
  std::vector<PromptRow> for_job(std::int64_t job_id) const;
  std::optional<PromptRow> get(std::int64_t job_id, const std::string& id) const;
  /// Compare-and-set: records the answer only if the prompt is still open; false otherwise.
  bool answer(std::int64_t job_id, const std::string& id, const std::string& answer, const std::string& remark,
              const std::string& by);

 private:
  std::shared_ptr<Database> db_;
};

// ---- registers: customers, their terminals, the stations' standards ----------------
struct CustomerRow {
  std::int64_t id = 0;
  std::string name, address;
  std::string created_by;
  std::int64_t created_at_ms = 0, updated_at_ms = 0;
};

struct TerminalRow {
  std::int64_t id = 0;
  std::int64_t customer_id = 0;
  std::string maker, model, serial;
  std::string limits_json = "{}";  ///< the terminal's specification: {"<item>.<quantity>": limit}
  std::string created_by;
  std::int64_t created_at_ms = 0, updated_at_ms = 0;
};

/// A measurement standard of a station (turntable, simulator, power supply):
/// its identity, its calibration certificate and when that is due again.
struct StandardRow {
  std::int64_t id = 0;
  std::string name, identity, certificate;
  std::string uncertainty;  ///< as its certificate states it, e.g. "5e-5 (k = 2)"
  std::string due;          ///< YYYY-MM-DD: valid through that day
  std::string station;
  std::string created_by;
  std::int64_t created_at_ms = 0, updated_at_ms = 0;
};

class RegisterRepository {
 public:
  explicit RegisterRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  std::int64_t add_customer(const CustomerRow& c);
  std::optional<CustomerRow> customer(std::int64_t id) const;
  /// Newest first; `before_id` > 0 continues a page.
  std::vector<CustomerRow> customers(int limit, std::int64_t before_id) const;
  void update_customer(const CustomerRow& c);

  /// Throws DbError naming the terminal when maker, model and serial are registered already.
  std::int64_t add_terminal(const TerminalRow& t);
  std::optional<TerminalRow> terminal(std::int64_t id) const;
  std::optional<TerminalRow> terminal_by_identity(const std::string& maker, const std::string& model,
                                                  const std::string& serial) const;
  std::vector<TerminalRow> terminals(int limit, std::int64_t before_id) const;
  void update_terminal(const TerminalRow& t);

  std::int64_t add_standard(const StandardRow& s);
  std::optional<StandardRow> standard(std::int64_t id) const;
  std::vector<StandardRow> standards(int limit, std::int64_t before_id) const;
  /// The station's standards, by id.
  std::vector<StandardRow> standards_of(const std::string& station) const;
  void update_standard(const StandardRow& s);

 private:
  std::shared_ptr<Database> db_;
};

// ---- results ----------------------------------------------------------------------
struct ResultRow {
  std::int64_t id = 0;
  std::int64_t job_id = 0;
  std::string item;        ///< "scale_factor"
  std::string axis;        ///< "x", "y", "z" (or "" when not per axis)
  std::string quantity;    ///< "K", "K_error_ppm", "nonlinearity_ppm", "asymmetry_ppm"
  double value = 0;
  std::string unit;        ///< "1", "ppm", …
  double U = 0;            ///< expanded uncertainty (NaN when not stated)
  double k = 2;
  std::string estimator_version;
  std::string params_json;
  std::string record_hash;
  std::string budget_json; ///< the uncertainty budget's components
  int run = 0;             ///< the run (1, 2, 3) of a per-run result; 0 when not per run
  double after_s = std::numeric_limits<double>::quiet_NaN();  ///< hold time after a GNSS cut; NaN when none
};

class ResultRepository {
 public:
  explicit ResultRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  void add(const std::vector<ResultRow>& rows);   ///< one transaction
  std::vector<ResultRow> for_job(std::int64_t job_id) const;

 private:
  std::shared_ptr<Database> db_;
};

// ---- people and credentials ---------------------------------------------------------
struct UserRow {
  std::int64_t id = 0;
  std::string username;
  std::string password_hash;   ///< libsodium crypto_pwhash_str
  std::string role;            ///< operator, reviewer, admin
  std::int64_t created_at_ms = 0;
  bool revoked = false;        ///< a revoked user cannot log in; the row stays on record
  std::int64_t revoked_at_ms = 0;  ///< 0 while not revoked
};

struct TokenRow {
  std::int64_t id = 0;
  std::string name;
  std::string role;
  std::string token_hash;      ///< hex of a keyed BLAKE2b of the token; the token itself is never stored
  std::int64_t created_at_ms = 0;
  bool revoked = false;
  std::int64_t revoked_at_ms = 0;  ///< 0 while not revoked (and for tokens revoked before schema v3)
};

struct SessionRow {
  std::string id_hash;         ///< hash of the cookie value
  std::int64_t user_id = 0;
  std::string csrf_token;
  std::int64_t expires_at_ms = 0;
};

class AuthRepository {
 public:
  explicit AuthRepository(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  std::int64_t add_user(const std::string& username, const std::string& password_hash, const std::string& role);
  std::optional<UserRow> user_by_name(const std::string& username) const;
  std::optional<UserRow> user_by_id(std::int64_t id) const;
  std::int64_t count_users() const;
  /// Users, newest first; `before_id` > 0 continues a page (cursor = last id seen).
  std::vector<UserRow> list_users(int limit, std::int64_t before_id = 0) const;

  enum class UserRevocation { revoked, not_found, already_revoked, last_admin };
  /// In one transaction: marks the user revoked and deletes their sessions, unless
  /// they are the last admin that is not revoked (then nothing changes).
  UserRevocation revoke_user(std::int64_t id);

  std::int64_t add_token(const std::string& name, const std::string& role, const std::string& token_hash);
  std::optional<TokenRow> token_by_hash(const std::string& token_hash) const;
  std::optional<TokenRow> token_by_id(std::int64_t id) const;
  /// Tokens, newest first; `before_id` > 0 continues a page (cursor = last id seen).
  std::vector<TokenRow> list_tokens(int limit, std::int64_t before_id = 0) const;
  /// Marks a token revoked (it stays on record; the first revocation's time is
  /// kept); throws DbError when there is no such token.
  void revoke_token(std::int64_t id);

  void add_session(const SessionRow& s);
  std::optional<SessionRow> session(const std::string& id_hash, std::int64_t now_ms) const;
  void delete_session(const std::string& id_hash);

  /// A per-installation secret (created on first use, 32 random bytes, hex).
  std::string server_secret();

 private:
  std::shared_ptr<Database> db_;
};

// ---- audit log (append-only, hash-chained) --------------------------------------------
class AuditLog {
 public:
  explicit AuditLog(std::shared_ptr<Database> db) : db_(std::move(db)) {}
  /// hash_i = SHA-256(hash_{i−1} | time | actor | action | detail), byte for byte:
  ///   32 bytes  hash_{i−1} (raw, not hex; 32 zero bytes before the first row)
  ///   i64 LE    time_ms (Unix ms)
  ///   then actor, action, detail, each as u32 LE byte length + UTF-8 bytes.
  /// Stored as lowercase hex in audit_log.prev_hash and audit_log.hash; seq runs 1, 2, 3, …
  void append(const std::string& actor, const std::string& action, const std::string& detail);
  /// Recomputes the chain; false when any row was altered or removed (a gap in
  /// seq, a broken link, a wrong hash, or rows missing after the last one kept).
  bool verify() const;

 private:
  std::shared_ptr<Database> db_;
};

}  // namespace navcal::db
