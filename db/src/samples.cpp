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
constexpr std::size_t kColumns = 10;  // 3 time tags, gyro x/y/z, accel x/y/z, temperature
constexpr std::size_t kBytesPerSample = kColumns * 8;

void put_u64(std::uint8_t* p, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) p[k] = static_cast<std::uint8_t>(v >> (8 * k));
}

std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(p[k]) << (8 * k);
  return v;
}

std::vector<std::uint8_t> encode(std::span<const core::ImuSample> block) {
  const std::size_t n = block.size();
  std::vector<std::uint8_t> out(1 + kBytesPerSample * n);
  out[0] = kPayloadFormat;
  std::uint8_t* col = out.data() + 1;
  auto put_int_column = [&](auto get) {
    for (std::size_t i = 0; i < n; ++i) put_u64(col + 8 * i, static_cast<std::uint64_t>(get(block[i])));
    col += 8 * n;
  };
  auto put_double_column = [&](auto get) {
    for (std::size_t i = 0; i < n; ++i) put_u64(col + 8 * i, std::bit_cast<std::uint64_t>(static_cast<double>(get(block[i]))));
    col += 8 * n;
  };
  put_int_column([](const core::ImuSample& s) { return s.device_time_ns; });
  put_int_column([](const core::ImuSample& s) { return s.host_steady_ns; });
  put_int_column([](const core::ImuSample& s) { return s.host_system_ns; });
  for (int a = 0; a < 3; ++a) put_double_column([a](const core::ImuSample& s) { return s.gyro_radps[a]; });
  for (int a = 0; a < 3; ++a) put_double_column([a](const core::ImuSample& s) { return s.accel_mps2[a]; });
  put_double_column([](const core::ImuSample& s) { return s.temperature_c; });
  return out;
}

/// Reads a stored block, keeping the samples whose device time is in [t0, t1].
void decode_into(std::span<const std::uint8_t> payload, std::int64_t n_stored, std::int64_t block_id,
                 core::GpsTimeNs t0, core::GpsTimeNs t1, std::vector<core::ImuSample>& out) {
  const std::string where = "IMU block " + std::to_string(block_id);
  if (payload.empty()) throw DbError(where + " has an empty payload");
  if (payload[0] != kPayloadFormat) {
    throw DbError(where + " has payload format " + std::to_string(payload[0]) + "; this navcal reads format " +
                  std::to_string(kPayloadFormat));
  }
  if ((payload.size() - 1) % kBytesPerSample != 0 ||
      (payload.size() - 1) / kBytesPerSample != static_cast<std::uint64_t>(n_stored)) {
    throw DbError(where + " is damaged: " + std::to_string(payload.size()) + " payload bytes for " +
                  std::to_string(n_stored) + " samples");
  }
  const std::size_t n = static_cast<std::size_t>(n_stored);
  const std::uint8_t* base = payload.data() + 1;
  auto at = [&](std::size_t column, std::size_t i) { return get_u64(base + 8 * (column * n + i)); };
  auto dbl = [&](std::size_t column, std::size_t i) { return std::bit_cast<double>(at(column, i)); };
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
        .bind(3, block.front().device_time_ns)
        .bind(4, block.back().device_time_ns)
        .bind(5, tmin->device_time_ns)
        .bind(6, tmax->device_time_ns)
        .bind(7, static_cast<std::int64_t>(block.size()))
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
    // The blocks' spans select candidate blocks; samples are then filtered one by one.
    auto st = db_->prepare(
        "SELECT id, n, payload FROM imu_blocks"
        " WHERE job_id = ? AND stream = ? AND t_max_ns >= ? AND t_min_ns <= ? ORDER BY seq");
    st.bind(1, job_id).bind(2, stream).bind(3, t0).bind(4, t1);
    while (st.step()) decode_into(st.col_blob_view(2), st.col_int(1), st.col_int(0), t0, t1, out);
  });
  return out;
}

std::int64_t SampleStore::count_imu(std::int64_t job_id, const std::string& stream) const {
  return detail::with_purpose("counting IMU samples of job " + std::to_string(job_id), [&] {
    auto st = db_->prepare("SELECT COALESCE(SUM(n), 0) FROM imu_blocks WHERE job_id = ? AND stream = ?");
    st.bind(1, job_id).bind(2, stream);
    st.step();
    return st.col_int(0);
  });
}

std::string SampleStore::record_hash(std::int64_t job_id) const {
  return detail::with_purpose("hashing the raw record of job " + std::to_string(job_id), [&] {
    detail::Sha256 h;
    auto st = db_->prepare("SELECT stream, seq, payload FROM imu_blocks WHERE job_id = ? ORDER BY stream, seq");
    st.bind(1, job_id);
    while (st.step()) {
      const auto payload = st.col_blob_view(2);
      h.string(st.col_text(0)).i64_le(st.col_int(1)).u64_le(payload.size()).bytes(payload.data(), payload.size());
    }
    const auto digest = h.finish();
    return detail::to_hex(digest);
  });
}

core::GpsTimeNs SampleStore::latest_time_ns() const {
  return detail::with_purpose("reading the latest time tag of the record store", [&] {
    auto st = db_->prepare("SELECT COALESCE(MAX(t_max_ns), 0) FROM imu_blocks");
    st.step();
    return static_cast<core::GpsTimeNs>(st.col_int(0));
  });
}

std::vector<SampleStore::StreamSummary> SampleStore::streams(std::int64_t job_id) const {
  return detail::with_purpose("listing the streams of job " + std::to_string(job_id), [&] {
    std::vector<StreamSummary> out;
    auto st = db_->prepare("SELECT stream, seq, n, payload FROM imu_blocks WHERE job_id = ? ORDER BY stream, seq");
    st.bind(1, job_id);
    std::optional<detail::Sha256> h;
    auto close = [&] {
      if (h) out.back().sha256 = detail::to_hex(h->finish());
    };
    while (st.step()) {
      const std::string name = st.col_text(0);
      if (out.empty() || out.back().name != name) {
        close();
        out.push_back({name, 0, ""});
        h.emplace();
      }
      const auto payload = st.col_blob_view(3);
      h->string(name).i64_le(st.col_int(1)).u64_le(payload.size()).bytes(payload.data(), payload.size());
      out.back().count += st.col_int(2);
    }
    close();
    return out;
  });
}

}  // namespace navcal::db
