// SampleStore: the raw IMU record, one row per block, columnar payload.
// The payload and record-hash layouts are specified in repositories.hpp.
#include <algorithm>
#include <bit>
#include <limits>

#include <optional>

#include "detail.hpp"
#include "navcal/db/repositories.hpp"

namespace navcal::db {
namespace {

constexpr std::uint8_t kPayloadFormat = 1;
constexpr std::uint8_t kNavPayloadFormat = 2;
constexpr std::uint8_t kEventPayloadFormat = 3;
constexpr std::size_t kNavColumns = 15;  // 3 time tags, lat, lon, h, v E/N/U, heading, pitch, roll, pdop, satellites, solution
constexpr std::size_t kColumns = 10;  // 3 time tags, gyro x/y/z, accel x/y/z, temperature

void put_u64(std::uint8_t* p, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) p[k] = static_cast<std::uint8_t>(v >> (8 * k));
}

std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(p[k]) << (8 * k);
  return v;
}

/// Writes a columnar payload: the format byte, then each column for every row.
template <class Row>
class ColumnWriter {
 public:
  ColumnWriter(std::span<const Row> rows, std::uint8_t format, std::size_t columns)
      : rows_(rows), out_(1 + 8 * columns * rows.size()) {
    out_[0] = format;
    col_ = out_.data() + 1;
  }
  template <class Get>
  void ints(Get get) {
    for (std::size_t i = 0; i < rows_.size(); ++i) put_u64(col_ + 8 * i, static_cast<std::uint64_t>(static_cast<std::int64_t>(get(rows_[i]))));
    col_ += 8 * rows_.size();
  }
  template <class Get>
  void doubles(Get get) {
    for (std::size_t i = 0; i < rows_.size(); ++i) put_u64(col_ + 8 * i, std::bit_cast<std::uint64_t>(static_cast<double>(get(rows_[i]))));
    col_ += 8 * rows_.size();
  }
  std::vector<std::uint8_t> take() { return std::move(out_); }

 private:
  std::span<const Row> rows_;
  std::vector<std::uint8_t> out_;
  std::uint8_t* col_ = nullptr;
};

std::vector<std::uint8_t> encode(std::span<const core::ImuSample> block) {
  ColumnWriter<core::ImuSample> w(block, kPayloadFormat, kColumns);
  w.ints([](const core::ImuSample& s) { return s.device_time_ns; });
  w.ints([](const core::ImuSample& s) { return s.host_steady_ns; });
  w.ints([](const core::ImuSample& s) { return s.host_system_ns; });
  for (int a = 0; a < 3; ++a) w.doubles([a](const core::ImuSample& s) { return s.gyro_radps[a]; });
  for (int a = 0; a < 3; ++a) w.doubles([a](const core::ImuSample& s) { return s.accel_mps2[a]; });
  w.doubles([](const core::ImuSample& s) { return s.temperature_c; });
  return w.take();
}

/// Reads a columnar payload of n rows (after its format byte, checked by the
/// caller): DbError naming the block when its size does not fit n rows.
struct ColumnReader {
  ColumnReader(std::span<const std::uint8_t> payload, std::int64_t n_stored, std::size_t columns, const std::string& where,
               const char* rows)
      : n(static_cast<std::size_t>(n_stored)), base(payload.data() + 1) {
    const std::size_t bytes = 8 * columns;
    if ((payload.size() - 1) % bytes != 0 || (payload.size() - 1) / bytes != static_cast<std::uint64_t>(n_stored))
      throw DbError(where + " is damaged: " + std::to_string(payload.size()) + " payload bytes for " +
                    std::to_string(n_stored) + " " + rows);
  }
  std::uint64_t at(std::size_t column, std::size_t i) const { return get_u64(base + 8 * (column * n + i)); }
  double dbl(std::size_t column, std::size_t i) const { return std::bit_cast<double>(at(column, i)); }
  std::size_t n;
  const std::uint8_t* base;
};

/// Reads a stored block, keeping the samples whose device time is in [t0, t1].
void decode_into(std::span<const std::uint8_t> payload, std::int64_t n_stored, std::int64_t block_id,
                 core::GpsTimeNs t0, core::GpsTimeNs t1, std::vector<core::ImuSample>& out) {
  const std::string where = "IMU block " + std::to_string(block_id);
  if (payload.empty()) throw DbError(where + " has an empty payload");
  if (payload[0] != kPayloadFormat) {
    if (payload[0] == kNavPayloadFormat || payload[0] == kEventPayloadFormat)
      throw DbError(where + " holds " + (payload[0] == kNavPayloadFormat ? "navigation epochs" : "events") +
                    ", not IMU samples: read it as such");
    throw DbError(where + " has payload format " + std::to_string(payload[0]) + "; this navcal reads formats 1–3");
  }
  const ColumnReader col(payload, n_stored, kColumns, where, "samples");
  const std::size_t n = col.n;
  auto at = [&](std::size_t c, std::size_t i) { return col.at(c, i); };
  auto dbl = [&](std::size_t c, std::size_t i) { return col.dbl(c, i); };
  for (std::size_t i = 0; i < n; ++i) {
    const auto t = static_cast<core::GpsTimeNs>(at(0, i));
    if (t < t0 || t > t1) continue;
    core::ImuSample s;
    s.device_time_ns = t;
    s.host_steady_ns = static_cast<std::int64_t>(at(1, i));
    s.host_system_ns = static_cast<std::int64_t>(at(2, i));
    s.gyro_radps = {dbl(3, i), dbl(4, i), dbl(5, i)};
    s.accel_mps2 = {dbl(6, i), dbl(7, i), dbl(8, i)};
    s.temperature_c = dbl(9, i);
    out.push_back(s);
  }
}

std::vector<std::uint8_t> encode_nav(std::span<const core::NavEpoch> block) {
  ColumnWriter<core::NavEpoch> w(block, kNavPayloadFormat, kNavColumns);
  w.ints([](const core::NavEpoch& e) { return e.t; });
  w.ints([](const core::NavEpoch& e) { return e.host_steady_ns; });
  w.ints([](const core::NavEpoch& e) { return e.host_system_ns; });
  w.doubles([](const core::NavEpoch& e) { return e.lat_rad; });
  w.doubles([](const core::NavEpoch& e) { return e.lon_rad; });
  w.doubles([](const core::NavEpoch& e) { return e.height_m; });
  for (int a = 0; a < 3; ++a) w.doubles([a](const core::NavEpoch& e) { return e.v_enu_mps[a]; });
  w.doubles([](const core::NavEpoch& e) { return e.heading_rad; });
  w.doubles([](const core::NavEpoch& e) { return e.pitch_rad; });
  w.doubles([](const core::NavEpoch& e) { return e.roll_rad; });
  w.doubles([](const core::NavEpoch& e) { return e.pdop; });
  w.ints([](const core::NavEpoch& e) { return e.satellites; });
  w.ints([](const core::NavEpoch& e) { return static_cast<std::int64_t>(e.solution); });
  return w.take();
}

void decode_nav_into(std::span<const std::uint8_t> payload, std::int64_t n_stored, std::int64_t block_id,
                     core::GpsTimeNs t0, core::GpsTimeNs t1, std::vector<core::NavEpoch>& out) {
  const std::string where = "record block " + std::to_string(block_id);
  if (payload.empty()) throw DbError(where + " has an empty payload");
  if (payload[0] != kNavPayloadFormat)
    throw DbError(where + " has payload format " + std::to_string(payload[0]) + ", not navigation epochs (format 2)");
  const ColumnReader col(payload, n_stored, kNavColumns, where, "epochs");
  const std::size_t n = col.n;
  auto at = [&](std::size_t c, std::size_t i) { return col.at(c, i); };
  auto dbl = [&](std::size_t c, std::size_t i) { return col.dbl(c, i); };
  for (std::size_t i = 0; i < n; ++i) {
    const auto t = static_cast<core::GpsTimeNs>(at(0, i));
    if (t < t0 || t > t1) continue;
    core::NavEpoch e;
    e.t = t;
    e.host_steady_ns = static_cast<std::int64_t>(at(1, i));
    e.host_system_ns = static_cast<std::int64_t>(at(2, i));
    e.lat_rad = dbl(3, i);
    e.lon_rad = dbl(4, i);
    e.height_m = dbl(5, i);
    e.v_enu_mps = {dbl(6, i), dbl(7, i), dbl(8, i)};
    e.heading_rad = dbl(9, i);
    e.pitch_rad = dbl(10, i);
    e.roll_rad = dbl(11, i);
    e.pdop = dbl(12, i);
    e.satellites = static_cast<int>(static_cast<std::int64_t>(at(13, i)));
    const auto sol = static_cast<std::int64_t>(at(14, i));
    if (sol < 0 || sol > static_cast<std::int64_t>(core::NavSolution::RtkFixed))
      throw DbError(where + " is damaged: epoch " + std::to_string(i) + " has solution code " + std::to_string(sol));
    e.solution = static_cast<core::NavSolution>(sol);
    out.push_back(e);
  }
}

std::vector<std::uint8_t> encode_events(std::span<const SampleStore::Event> block) {
  std::vector<std::uint8_t> out{kEventPayloadFormat};
  for (const auto& e : block) {
    std::uint8_t head[12];
    put_u64(head, static_cast<std::uint64_t>(e.t_ns));
    const auto len = static_cast<std::uint32_t>(e.json.size());
    for (int k = 0; k < 4; ++k) head[8 + k] = static_cast<std::uint8_t>(len >> (8 * k));
    out.insert(out.end(), head, head + 12);
    out.insert(out.end(), e.json.begin(), e.json.end());
  }
  return out;
}

void decode_events_into(std::span<const std::uint8_t> payload, std::int64_t n_stored, std::int64_t block_id,
                        std::vector<SampleStore::Event>& out) {
  const std::string where = "record block " + std::to_string(block_id);
  if (payload.empty() || payload[0] != kEventPayloadFormat)
    throw DbError(where + " has payload format " + (payload.empty() ? std::string("(none)") : std::to_string(payload[0])) +
                  ", not events (format 3)");
  std::size_t at = 1;
  for (std::int64_t i = 0; i < n_stored; ++i) {
    if (payload.size() - at < 12) throw DbError(where + " is damaged: event " + std::to_string(i) + " is cut short");
    SampleStore::Event e;
    e.t_ns = static_cast<core::GpsTimeNs>(get_u64(payload.data() + at));
    std::uint32_t len = 0;
    for (int k = 0; k < 4; ++k) len |= static_cast<std::uint32_t>(payload[at + 8 + k]) << (8 * k);
    at += 12;
    if (payload.size() - at < len) throw DbError(where + " is damaged: event " + std::to_string(i) + " is cut short");
    e.json.assign(reinterpret_cast<const char*>(payload.data() + at), len);
    at += len;
    out.push_back(std::move(e));
  }
  if (at != payload.size()) throw DbError(where + " is damaged: bytes after its last event");
}

/// Calls f(payload, n, block id) for each block of the stream whose span meets
/// [t0, t1], in stored order: the blocks' spans select the candidates, the
/// decoder then filters sample by sample. The stream is walked in seq order on
/// its (job_id, stream, seq) index and the spans tested on each row ("+" keeps
/// the planner off the span index, whose order would need every selected
/// payload copied through a temporary sort and spilled to temporary files).
template <class F>
void each_block_in(Database& db, std::int64_t job_id, const std::string& stream, core::GpsTimeNs t0, core::GpsTimeNs t1, F f) {
  auto st = db.prepare(
      "SELECT id, n, payload FROM imu_blocks"
      " WHERE job_id = ? AND stream = ? AND +t_max_ns >= ? AND +t_min_ns <= ? ORDER BY seq");
  st.bind(1, job_id).bind(2, stream).bind(3, t0).bind(4, t1);
  while (st.step()) f(st.col_blob_view(2), st.col_int(1), st.col_int(0));
}

}  // namespace

std::int64_t SampleStore::append_imu(std::int64_t job_id, const std::string& stream,
                                     std::span<const core::ImuSample> block) {
  const std::string what = "IMU block for job " + std::to_string(job_id) + " stream '" + stream + "'";
  if (stream.empty()) throw DbError("cannot append an " + what + ": the stream needs a name");
  if (block.empty()) throw DbError("cannot append an " + what + " without samples");
  auto [tmin, tmax] = std::minmax_element(block.begin(), block.end(), [](const auto& a, const auto& b) {
    return a.device_time_ns < b.device_time_ns;
  });
  const auto payload = encode(block);
  return append_block(job_id, stream, what, block.front().device_time_ns, block.back().device_time_ns,
                      tmin->device_time_ns, tmax->device_time_ns, static_cast<std::int64_t>(block.size()), payload);
}

std::int64_t SampleStore::append_block(std::int64_t job_id, const std::string& stream, const std::string& what,
                                       core::GpsTimeNs t_first, core::GpsTimeNs t_last, core::GpsTimeNs t_min,
                                       core::GpsTimeNs t_max, std::int64_t n, const std::vector<std::uint8_t>& payload) {
  return detail::with_purpose("appending an " + what, [&] {
    // One statement: the next seq of the stream is taken and the row written
    // atomically, so concurrent appenders (even on other connections) cannot collide.
    auto st = db_->prepare(
        "INSERT INTO imu_blocks (job_id, stream, seq, t_first_ns, t_last_ns, t_min_ns, t_max_ns, n, payload,"
        " created_at_ms)"
        " SELECT ?1, ?2, COALESCE(MAX(seq) + 1, 0), ?3, ?4, ?5, ?6, ?7, ?8, ?9"
        " FROM imu_blocks WHERE job_id = ?1 AND stream = ?2");
    st.bind(1, job_id)
        .bind(2, stream)
        .bind(3, t_first)
        .bind(4, t_last)
        .bind(5, t_min)
        .bind(6, t_max)
        .bind(7, n)
        .bind_blob(8, payload.data(), payload.size())
        .bind(9, detail::now_ms())
        .run();
    return db_->last_insert_id();
  });
}

std::vector<core::ImuSample> SampleStore::read_imu(std::int64_t job_id, const std::string& stream,
                                                   core::GpsTimeNs t0, core::GpsTimeNs t1) const {
  std::vector<core::ImuSample> out;
  if (t1 < t0) return out;
  detail::with_purpose("reading IMU samples of job " + std::to_string(job_id) + " stream '" + stream + "'", [&] {
    each_block_in(*db_, job_id, stream, t0, t1, [&](std::span<const std::uint8_t> payload, std::int64_t n, std::int64_t id) {
      decode_into(payload, n, id, t0, t1, out);
    });
  });
  return out;
}

std::int64_t SampleStore::append_nav(std::int64_t job_id, const std::string& stream,
                                     std::span<const core::NavEpoch> block) {
  const std::string what = "navigation block for job " + std::to_string(job_id) + " stream '" + stream + "'";
  if (stream.empty()) throw DbError("cannot append a " + what + ": the stream needs a name");
  if (block.empty()) throw DbError("cannot append a " + what + " without epochs");
  auto [tmin, tmax] = std::minmax_element(block.begin(), block.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  return append_block(job_id, stream, what, block.front().t, block.back().t, tmin->t, tmax->t,
                      static_cast<std::int64_t>(block.size()), encode_nav(block));
}

std::vector<core::NavEpoch> SampleStore::read_nav(std::int64_t job_id, const std::string& stream, core::GpsTimeNs t0,
                                                  core::GpsTimeNs t1) const {
  std::vector<core::NavEpoch> out;
  if (t1 < t0) return out;
  detail::with_purpose("reading navigation epochs of job " + std::to_string(job_id) + " stream '" + stream + "'", [&] {
    each_block_in(*db_, job_id, stream, t0, t1, [&](std::span<const std::uint8_t> payload, std::int64_t n, std::int64_t id) {
      decode_nav_into(payload, n, id, t0, t1, out);
    });
  });
  return out;
}

std::int64_t SampleStore::append_events(std::int64_t job_id, const std::string& stream, std::span<const Event> block) {
  const std::string what = "event block for job " + std::to_string(job_id) + " stream '" + stream + "'";
  if (stream.empty()) throw DbError("cannot append an " + what + ": the stream needs a name");
  if (block.empty()) throw DbError("cannot append an " + what + " without events");
  for (const auto& e : block)
    if (e.json.size() > 1'000'000) throw DbError("cannot append an " + what + ": an event of over 1 MB");
  auto [tmin, tmax] = std::minmax_element(block.begin(), block.end(), [](const auto& a, const auto& b) { return a.t_ns < b.t_ns; });
  return append_block(job_id, stream, what, block.front().t_ns, block.back().t_ns, tmin->t_ns, tmax->t_ns,
                      static_cast<std::int64_t>(block.size()), encode_events(block));
}

std::vector<SampleStore::Event> SampleStore::read_events(std::int64_t job_id, const std::string& stream) const {
  std::vector<Event> out;
  detail::with_purpose("reading events of job " + std::to_string(job_id) + " stream '" + stream + "'", [&] {
    auto st = db_->prepare("SELECT id, n, payload FROM imu_blocks WHERE job_id = ? AND stream = ? ORDER BY seq");
    st.bind(1, job_id).bind(2, stream);
    while (st.step()) decode_events_into(st.col_blob_view(2), st.col_int(1), st.col_int(0), out);
  });
  return out;
}

std::int64_t SampleStore::count(std::int64_t job_id, const std::string& stream) const { return count_imu(job_id, stream); }

std::int64_t SampleStore::count_imu(std::int64_t job_id, const std::string& stream) const {
  return detail::with_purpose("counting IMU samples of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare("SELECT COALESCE(SUM(n), 0) FROM imu_blocks WHERE job_id = ? AND stream = ?");
    st.bind(1, job_id).bind(2, stream);
    st.step();
    return st.col_int(0);
  });
}

namespace {

/// record_hash's layout over every block of the job, in one pass; with
/// `per_stream`, each stream's blocks hashed apart as well (a second SHA-256
/// of every payload, which the record's hash alone does not need).
SampleStore::RecordDigest hash_blocks(Database& db, std::int64_t job_id, bool per_stream) {
  SampleStore::RecordDigest out;
  detail::Sha256 record;
  std::optional<detail::Sha256> stream;
  const auto close = [&] {
    if (stream) out.streams.back().sha256 = detail::to_hex(stream->finish());
  };
  auto st = db.prepare("SELECT stream, seq, payload FROM imu_blocks WHERE job_id = ? ORDER BY stream, seq");
  st.bind(1, job_id);
  while (st.step()) {
    const std::string name = st.col_text(0);
    const auto payload = st.col_blob_view(2);
    const std::int64_t seq = st.col_int(1);
    record.string(name).i64_le(seq).u64_le(payload.size()).bytes(payload.data(), payload.size());
    if (!per_stream) continue;
    if (out.streams.empty() || out.streams.back().name != name) {
      close();
      out.streams.push_back({name, ""});
      stream.emplace();
    }
    stream->string(name).i64_le(seq).u64_le(payload.size()).bytes(payload.data(), payload.size());
  }
  close();
  out.record_sha256 = detail::to_hex(record.finish());
  return out;
}

}  // namespace

std::string SampleStore::record_hash(std::int64_t job_id) const {
  return detail::with_purpose("hashing the raw record of job " + std::to_string(job_id),
                              [&] { return hash_blocks(*db_, job_id, false).record_sha256; });
}

SampleStore::RecordDigest SampleStore::digest(std::int64_t job_id) const {
  return detail::with_purpose("hashing the raw record of job " + std::to_string(job_id),
                              [&] { return hash_blocks(*db_, job_id, true); });
}

SampleStore::RecordExtent SampleStore::extent(std::int64_t job_id) const {
  return detail::with_purpose("reading the extent of the raw record of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare("SELECT COUNT(*), COALESCE(MAX(id), 0) FROM imu_blocks WHERE job_id = ?");
    st.bind(1, job_id);
    st.step();
    return RecordExtent{st.col_int(0), st.col_int(1)};
  });
}

core::GpsTimeNs SampleStore::latest_time_ns() const {
  return detail::with_purpose("reading the latest time tag of the record store", [&] {
    auto st = db_->prepare("SELECT COALESCE(MAX(t_max_ns), 0) FROM imu_blocks");
    st.step();
    return static_cast<core::GpsTimeNs>(st.col_int(0));
  });
}

core::GpsTimeNs SampleStore::latest_time_ns(std::int64_t job_id, const std::string& stream) const {
  return detail::with_purpose("reading the latest time tag of stream '" + stream + "' of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare("SELECT COALESCE(MAX(t_max_ns), 0) FROM imu_blocks WHERE job_id = ? AND stream = ?");
    st.bind(1, job_id).bind(2, stream);
    st.step();
    return static_cast<core::GpsTimeNs>(st.col_int(0));
  });
}

std::vector<SampleStore::StreamSummary> SampleStore::streams(std::int64_t job_id) const {
  return detail::with_purpose("listing the streams of job " + std::to_string(job_id), [&] {
    std::vector<StreamSummary> out;
    auto st = db_->prepare("SELECT stream, SUM(n) FROM imu_blocks WHERE job_id = ? GROUP BY stream ORDER BY stream");
    st.bind(1, job_id);
    while (st.step()) out.push_back({st.col_text(0), st.col_int(1), StreamKind::Imu});
    for (auto& stream : out) {
      // The format byte leads the payload: one byte of the stream's first block.
      auto first = db_->prepare("SELECT substr(payload, 1, 1) FROM imu_blocks WHERE job_id = ? AND stream = ? ORDER BY seq LIMIT 1");
      first.bind(1, job_id).bind(2, stream.name);
      const auto format = first.step() ? first.col_blob_view(0) : std::span<const std::uint8_t>();
      if (format.empty() || format[0] < 1 || format[0] > 3)
        throw DbError("stream '" + stream.name + "' of job " + std::to_string(job_id) + " has payload format " +
                      (format.empty() ? std::string("(none)") : std::to_string(format[0])) + "; this navcal reads formats 1–3");
      stream.kind = static_cast<StreamKind>(format[0]);
    }
    return out;
  });
}

}  // namespace navcal::db
