#include "navcal/drivers/emulators/virtual_terminal.hpp"
#include "navcal/drivers/formats/json_text.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "navcal/core/earth.hpp"
#include "navcal/core/random.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/formats/novatel.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "asio_server.hpp"

namespace navcal::drivers::emulators {

namespace asio = boost::asio;
using asio::ip::tcp;

// ───────────────────────────── configuration from JSON ─────────────────────────────
namespace {

using json = nlohmann::json;

[[noreturn]] void bad_field(const std::string& path, const std::string& problem) {
  throw std::invalid_argument("virtual terminal config: " + path + " " + problem);
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

double number(const json& j, const std::string& path) {
  if (!j.is_number()) bad_field(path, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) bad_field(path, "must be a finite number");
  return v;
}

double number_within(const json& j, const std::string& path, double lo, double hi, const char* unit) {
  const double v = number(j, path);
  if (!(v >= lo && v <= hi)) bad_field(path, "must be within " + fmt(lo) + "…" + fmt(hi) + " " + unit + ", got " + fmt(v));
  return v;
}

/// |v| < limit for each of three numbers.
Eigen::Vector3d vec3_below(const json& j, const std::string& path, double limit, const char* unit) {
  if (!j.is_array() || j.size() != 3) bad_field(path, "must be an array of 3 numbers (x, y, z)");
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string p = path + "[" + std::to_string(i) + "]";
    v[static_cast<Eigen::Index>(i)] = number(j[i], p);
    if (!(std::abs(v[static_cast<Eigen::Index>(i)]) < limit))
      bad_field(p, "must be smaller than " + fmt(limit) + " " + unit + " in magnitude, got " + fmt(v[static_cast<Eigen::Index>(i)]));
  }
  return v;
}

void object_with_keys(const json& j, const std::string& path, std::initializer_list<const char*> keys) {
  if (!j.is_object()) bad_field(path, "must be an object");
  for (const auto& [k, _] : j.items()) {
    bool known = false;
    std::string list;
    for (const char* key : keys) {
      known = known || k == key;
      list += (list.empty() ? "" : ", ") + std::string(key);
    }
    if (!known) bad_field(path.empty() ? k : path + "." + k, "is not a known field (expected one of: " + list + ")");
  }
}

}  // namespace

namespace {

/// The own-IMU error terms the document names, taken from `parsed` (read by
/// formats::imu_error_model_from_json) into `into`; the others stay as they are.
void merge_present(const json& j, const core::ImuErrorModel& parsed, core::ImuErrorModel& into) {
  const auto misalignment = [](const json& obj, const Eigen::Matrix3d& from, Eigen::Matrix3d& to) {
    struct Entry { const char* key; int row, col; };
    constexpr Entry entries[] = {{"yx", 1, 0}, {"zx", 2, 0}, {"xy", 0, 1}, {"zy", 2, 1}, {"xz", 0, 2}, {"yz", 1, 2}};
    for (const auto& e : entries)
      if (obj.contains(e.key)) to(e.row, e.col) = from(e.row, e.col);
  };
  if (j.contains("gyro")) {
    const json& g = j["gyro"];
    const auto& pg = parsed.gyro;
    const auto& pn = parsed.gyro_noise;
    auto& ig = into.gyro;
    auto& in = into.gyro_noise;
    if (g.contains("scale_factor_ppm")) ig.scale_factor_error = pg.scale_factor_error;
    if (g.contains("bias_dph")) ig.bias_radps = pg.bias_radps;
    if (g.contains("misalignment_arcsec")) misalignment(g["misalignment_arcsec"], pg.misalignment_rad, ig.misalignment_rad);
    if (g.contains("arw_dpsh")) ig.arw_radpsqrts = pg.arw_radpsqrts;
    if (g.contains("bias_white_dph")) in.bias_white_sigma = pn.bias_white_sigma;
    if (g.contains("scale_factor_white_ppm")) in.scale_factor_white_sigma = pn.scale_factor_white_sigma;
    if (g.contains("misalignment_white_arcsec")) in.misalignment_white_sigma_rad = pn.misalignment_white_sigma_rad;
    if (g.contains("bias_instability_dph")) in.bias_instability_sigma = pn.bias_instability_sigma;
    if (g.contains("bias_instability_tau_s")) in.bias_instability_tau_s = pn.bias_instability_tau_s;
    if (g.contains("rrw_dphsh")) in.random_walk = pn.random_walk;
  }
  if (j.contains("accel")) {
    const json& a = j["accel"];
    const auto& pa = parsed.accel;
    const auto& pn = parsed.accel_noise;
    auto& ia = into.accel;
    auto& in = into.accel_noise;
    if (a.contains("scale_factor_ppm")) ia.scale_factor_error = pa.scale_factor_error;
    if (a.contains("bias_mg")) ia.bias_mps2 = pa.bias_mps2;
    if (a.contains("misalignment_arcsec")) misalignment(a["misalignment_arcsec"], pa.misalignment_rad, ia.misalignment_rad);
    if (a.contains("vrw_mpsh")) ia.vrw_mpspsqrts = pa.vrw_mpspsqrts;
    if (a.contains("bias_white_mg")) in.bias_white_sigma = pn.bias_white_sigma;
    if (a.contains("scale_factor_white_ppm")) in.scale_factor_white_sigma = pn.scale_factor_white_sigma;
    if (a.contains("misalignment_white_arcsec")) in.misalignment_white_sigma_rad = pn.misalignment_white_sigma_rad;
    if (a.contains("bias_instability_mg")) in.bias_instability_sigma = pn.bias_instability_sigma;
    if (a.contains("bias_instability_tau_s")) in.bias_instability_tau_s = pn.bias_instability_tau_s;
    if (a.contains("random_walk_mpssh")) in.random_walk = pn.random_walk;
  }
}

/// Plausibility of the E.json values a terminal model is given (imu_error_model_from_json
/// accepts any finite number): a value this far out is a typo, not a sensor.
void check_plausible(const json& j, const std::string& prefix) {
  const auto vec = [&](const json& obj, const char* key, const std::string& path, double limit, const char* unit) {
    if (!obj.contains(key)) return;
    for (std::size_t i = 0; i < 3; ++i) {
      const double v = obj[key][i].get<double>();
      if (!(std::abs(v) < limit))
        bad_field(path + "." + key + "[" + std::to_string(i) + "]",
                  "must be smaller than " + fmt(limit) + " " + unit + " in magnitude, got " + fmt(v));
    }
  };
  const auto mis = [&](const json& obj, const std::string& path) {
    if (!obj.contains("misalignment_arcsec")) return;
    for (const auto& [k, v] : obj["misalignment_arcsec"].items())
      // 10° is far beyond any fixture or sensor (SPEC §5: 0.001–0.1°).
      if (!(std::abs(v.get<double>()) <= 36000.0))
        bad_field(path + ".misalignment_arcsec." + k, "must be within ±36000″ (10°), got " + fmt(v.get<double>()));
  };
  if (j.contains("gyro")) {
    const std::string p = prefix + "gyro";
    vec(j["gyro"], "scale_factor_ppm", p, 1e5, "ppm");
    vec(j["gyro"], "bias_dph", p, 1e5, "°/h");
    mis(j["gyro"], p);
    if (j["gyro"].contains("arw_dpsh") && !(j["gyro"]["arw_dpsh"].get<double>() < 100.0))
      bad_field(p + ".arw_dpsh", "must be within 0…100 °/√h, got " + fmt(j["gyro"]["arw_dpsh"].get<double>()));
  }
  if (j.contains("accel")) {
    const std::string p = prefix + "accel";
    vec(j["accel"], "scale_factor_ppm", p, 1e5, "ppm");
    vec(j["accel"], "bias_mg", p, 1000.0, "mg");
    mis(j["accel"], p);
  }
}

/// {"gyro", "accel"} of `j` through formats::imu_error_model_from_json (the E.json reader).
core::ImuErrorModel read_imu_model(const json& j, const std::string& prefix) {
  json doc = json::object();
  for (const char* k : {"gyro", "accel"})
    if (j.contains(k)) doc[k] = j[k];
  std::optional<std::uint64_t> unused_seed;
  core::ImuErrorModel m;
  try {
    m = formats::imu_error_model_from_json(doc.dump(), "virtual terminal config", unused_seed);
  } catch (const formats::ScenarioJsonError& e) {
    std::string what = e.what();
    // "virtual terminal config: gyro.x …" → "virtual terminal config: filter_imu.gyro.x …"
    const std::string head = "virtual terminal config: ";
    if (!prefix.empty() && what.rfind(head, 0) == 0) what.insert(head.size(), prefix);
    throw std::invalid_argument(what);
  }
  check_plausible(j, prefix);
  return m;
}

std::string upper_word(const json& j, const std::string& path) {
  if (!j.is_string()) bad_field(path, "must be a string");
  return j.get<std::string>();
}

}  // namespace

VirtualTerminalConfig virtual_terminal_config_from_json(const std::string& json_text, VirtualTerminalConfig base) {
  json j;
  try {
    j = formats::parse_json_text(json_text);
  } catch (const formats::JsonTextError& e) {
    // parse_error for bad syntax, out_of_range for a number beyond a double (1e999).
    throw std::invalid_argument(std::string("virtual terminal config: not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object()) throw std::invalid_argument("virtual terminal config: the document must be a JSON object");
  object_with_keys(j, "", {"seed", "gyro", "accel", "output_format", "output_rate_hz", "imu_source", "internal_imu_rate_hz",
                           "sdk_port", "latitude_deg", "longitude_deg", "height_m", "temperature_c", "filter_imu",
                           "lever_arm_m", "gyrocompass_s", "height_hold_sigma_m"});

  VirtualTerminalConfig c = std::move(base);
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) bad_field("seed", "must be a non-negative integer");
    c.seed = j["seed"].get<std::uint64_t>();
  }
  if (j.contains("output_format")) {
    const std::string f = upper_word(j["output_format"], "output_format");
    const auto parsed = parse_output_format(f);
    if (!parsed) bad_field("output_format", "must be one of GTIMU, GPFPD, INSPVAXA, got \"" + f + "\"");
    c.output_format = *parsed;
  }
  if (j.contains("output_rate_hz")) {
    const double hi = max_output_rate_hz(c.output_format);
    c.output_rate_hz = number_within(j["output_rate_hz"], "output_rate_hz", kMinOutputRateHz, hi,
                                     (std::string("Hz (") + std::string(to_string(c.output_format)) + ")").c_str());
  }
  if (!j.contains("output_rate_hz") && j.contains("output_format") && !(c.output_rate_hz <= max_output_rate_hz(c.output_format)))
    bad_field("output_rate_hz", "must be given: the rate " + fmt(c.output_rate_hz) + " Hz is above the " +
                                    std::string(to_string(c.output_format)) + " limit of " + fmt(max_output_rate_hz(c.output_format)) + " Hz");
  if (j.contains("imu_source")) {
    const std::string s = upper_word(j["imu_source"], "imu_source");
    const auto parsed = parse_imu_source(s);
    if (!parsed) bad_field("imu_source", "must be INTERNAL or EXTERNAL, got \"" + s + "\"");
    c.imu_source = *parsed;
  }
  if (j.contains("internal_imu_rate_hz"))
    c.internal_imu_rate_hz = number_within(j["internal_imu_rate_hz"], "internal_imu_rate_hz", 1.0, 2000.0, "Hz");
  if (j.contains("sdk_port")) {
    if (!j["sdk_port"].is_number_unsigned() || j["sdk_port"].get<std::uint64_t>() > 65535)
      bad_field("sdk_port", "must be an integer within 0…65535 (0 = any free port)");
    c.sdk_port = static_cast<int>(j["sdk_port"].get<std::uint64_t>());
  }
  if (j.contains("latitude_deg")) c.latitude_rad = core::deg_to_rad(number_within(j["latitude_deg"], "latitude_deg", -90.0, 90.0, "°"));
  if (j.contains("longitude_deg")) c.longitude_rad = core::deg_to_rad(number_within(j["longitude_deg"], "longitude_deg", -180.0, 180.0, "°"));
  if (j.contains("height_m")) c.height_m = number_within(j["height_m"], "height_m", -12000.0, 100000.0, "m");
  if (j.contains("temperature_c")) c.temperature_c = number_within(j["temperature_c"], "temperature_c", -60.0, 125.0, "°C");
  if (j.contains("gyro") || j.contains("accel")) {
    const core::ImuErrorModel parsed = read_imu_model(j, "");
    merge_present(j, parsed, c.imu);
    try {
      core::validate(c.imu);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("virtual terminal config: ") + e.what());
    }
  }
  if (j.contains("filter_imu")) {
    object_with_keys(j["filter_imu"], "filter_imu", {"gyro", "accel"});
    c.nav.filter_imu = read_imu_model(j["filter_imu"], "filter_imu.");
  }
  if (j.contains("lever_arm_m")) c.nav.lever_arm_b_m = vec3_below(j["lever_arm_m"], "lever_arm_m", 100.0, "m");
  if (j.contains("gyrocompass_s"))
    c.nav.gyrocompass_s = number_within(j["gyrocompass_s"], "gyrocompass_s", std::max(1.0, c.nav.level_s), 3600.0, "s");
  if (j.contains("height_hold_sigma_m"))
    c.nav.height_hold_sigma_m = number_within(j["height_hold_sigma_m"], "height_hold_sigma_m", 0.0, 10000.0, "m (0 = off)");
  return c;
}

// ───────────────────────────────────── the emulator ─────────────────────────────────────
namespace {

// Outgoing-buffer policy for slow clients: every client gets every sentence,
// in order, or nothing. A client more than kMaxClientBacklogBytes behind
// (≈ 8 MB, some 100 000 sentences: about a minute at 2000 Hz) is disconnected
// and counted, rather than having sentences silently skipped: a gap in a
// calibration record must be visible, and a closed connection is (the link
// reports it), while missing lines in a stream that carries on are not.
constexpr std::size_t kMaxClientBacklogBytes = 8u << 20;
// Lines handed from the physics thread to the io thread wait here; same bound.
constexpr std::size_t kMaxOutboxBytes = 8u << 20;
// Step boundaries that miss each other by less than this are treated as
// continuous (dt_s is a double: rounding to ns can leave a few ns either way).
constexpr std::int64_t kContinuityToleranceNs = 1000;
// An SDK client that sends requests without reading the replies is dropped past this.
constexpr std::size_t kMaxSdkBacklogBytes = 64u << 10;

constexpr const char* kVendor = "navcal";
constexpr const char* kModel = "VT-1";
constexpr const char* kFirmware = "2.0.0";

std::int64_t period_from_rate(double rate_hz) { return std::llround(1e9 / rate_hz); }

/// First whole multiple of `period` strictly after t.
core::GpsTimeNs next_multiple_after(core::GpsTimeNs t, std::int64_t period) {
  const std::int64_t k = t >= 0 ? t / period : -((-t + period - 1) / period);
  return (k + 1) * period;
}

void check_config(const VirtualTerminalConfig& c) {
  const double hi = max_output_rate_hz(c.output_format);
  if (!(c.output_rate_hz >= kMinOutputRateHz && c.output_rate_hz <= hi))
    throw std::invalid_argument("virtual terminal: output rate must be within 1…" + fmt(hi) + " Hz for " +
                                std::string(to_string(c.output_format)) + ", got " + fmt(c.output_rate_hz));
  if (!(c.internal_imu_rate_hz >= 1.0 && c.internal_imu_rate_hz <= 2000.0))
    throw std::invalid_argument("virtual terminal: internal IMU rate must be within 1…2000 Hz, got " + fmt(c.internal_imu_rate_hz));
  if (!(std::abs(c.latitude_rad) < core::kPi / 2)) throw std::invalid_argument("virtual terminal: latitude must be within ±90° (exclusive)");
  if (!std::isfinite(c.longitude_rad)) throw std::invalid_argument("virtual terminal: longitude must be finite");
  if (!std::isfinite(c.temperature_c)) throw std::invalid_argument("virtual terminal: temperature must be finite");
  if (c.port < 0 || c.port > 65535) throw std::invalid_argument("virtual terminal: port must be within 0…65535");
  if (c.sdk_port < 0 || c.sdk_port > 65535) throw std::invalid_argument("virtual terminal: SDK port must be within 0…65535");
  if (c.serial_number.empty() || c.serial_number.size() > 32 ||
      c.serial_number.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-") != std::string::npos)
    throw std::invalid_argument("virtual terminal: serial number must be 1…32 letters, digits or '-'");
  try {
    core::validate(c.imu);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("virtual terminal: IMU error model: ") + e.what());
  }
}

VirtualTerminalConfig checked(VirtualTerminalConfig c) {
  check_config(c);
  c.nav.fallback_lat_rad = c.latitude_rad;
  c.nav.fallback_lon_rad = c.longitude_rad;
  c.nav.fallback_height_m = c.height_m;
  return c;
}

/// The $GPFPD status byte (low nibble per nmea0183.hpp's map; high nibble 0 = GPS).
std::uint8_t gpfpd_status(TerminalNavMode m) {
  switch (m) {
    case TerminalNavMode::Aligning: return 0x01;
    case TerminalNavMode::Inertial: return 0x02;
    case TerminalNavMode::Gnss: return 0x03;
    case TerminalNavMode::Rtk: return 0x05;
  }
  return 0x00;
}

struct OutputSettings {
  TerminalOutputFormat format = TerminalOutputFormat::Gtimu;
  double rate_hz = 100.0;
  std::int64_t period_ns = 10'000'000;
  TerminalImuSource source = TerminalImuSource::Internal;
};

/// The noise seed of a power-on: the configured seed and the GPS second the
/// terminal first senses, mixed (SplitMix64's output function). A terminal started
/// again draws new noise, as a real one does, instead of repeating the last
/// run's sequence: a job resumed after a restart would otherwise record the
/// same noise in two of its positions, which no Type A evaluation allows for.
std::uint64_t power_on_seed(std::uint64_t seed, core::GpsTimeNs t) {
  return core::splitmix64_mix(seed ^ (static_cast<std::uint64_t>(t / core::kNsPerSecond) * 0x9E3779B97F4A7C15ull));
}

}  // namespace

struct VirtualTerminal::Impl {
  struct Session;
  struct SdkSession;
  /// Bytes queued in the stream sessions (first: it outlives them).
  std::atomic<std::size_t> queued_total{0};

  explicit Impl(VirtualTerminalConfig c)
      : cfg(checked(std::move(c))),
        omega_ie_n(core::earth_rate_enu_radps(cfg.latitude_rad)),
        gravity_mps2(core::normal_gravity_mps2(cfg.latitude_rad, cfg.height_m)),
        internal_period_ns(period_from_rate(cfg.internal_imu_rate_hz)),
        synth(cfg.imu, cfg.seed),
        navigator(cfg.nav),
        garbage_rng(cfg.seed ^ 0x9E3779B97F4A7C15ull) {
    active.format = cfg.output_format;
    active.rate_hz = cfg.output_rate_hz;
    active.period_ns = period_from_rate(cfg.output_rate_hz);
    active.source = cfg.imu_source;
    imu_period_ns = own_imu_period();
  }

  const VirtualTerminalConfig cfg;
  const Eigen::Vector3d omega_ie_n;
  const double gravity_mps2;
  const std::int64_t internal_period_ns;

  // ── sensing and navigation (physics thread, simulator thread, SDK: under mu) ──
  mutable std::mutex mu;
  OutputSettings active;
  std::optional<OutputSettings> pending;
  core::AxisUp mount = core::AxisUp::PlusZ;
  core::ImuSynthesizer synth;
  bool powered_on = false;  ///< the noise of this power-on is drawn (at the first motion step)
  TerminalNavigator navigator;
  std::function<void(const TerminalNavOutput&)> observer;
  std::mt19937_64 garbage_rng;
  bool have_prev = false;
  core::GpsTimeNs prev_t1 = 0;
  core::GpsTimeNs accum_start = 0, next_epoch = 0;
  std::int64_t imu_period_ns = 0;  ///< sample period of the own IMU's current interval
  std::int64_t covered_ns = 0;
  Eigen::Vector3d sum_omega_dt = Eigen::Vector3d::Zero();  ///< ∫ω_ib_b dt [rad]
  Eigen::Vector3d sum_f_dt = Eigen::Vector3d::Zero();      ///< ∫f_b dt [m/s]
  bool nav_out_valid = false;
  core::GpsTimeNs nav_next_out = 0;  ///< next output epoch on the navigation's time line

  std::atomic<bool> silent{false}, garbage{false}, garbage_only{false};
  std::atomic<std::int64_t> link_delay_ns{0};  ///< the lagging-link fault (0 = off)
  std::atomic<std::uint64_t> sent{0}, slow_clients_dropped{0}, outbox_dropped{0};

  // ── hand-over to the io thread ──
  std::mutex out_mu;
  std::string outbox;
  bool flush_posted = false;
  bool running = false;  ///< under out_mu

  // ── network side (io thread only, except start/stop when it is not running) ──
  detail::IoThread net;
  tcp::acceptor acceptor{net.io()};
  tcp::acceptor sdk_acceptor{net.io()};
  std::set<std::shared_ptr<Session>> sessions;
  std::set<std::shared_ptr<SdkSession>> sdk_sessions;
  std::atomic<int> bound_port{0}, bound_sdk_port{0};
  /// Under the lagging-link fault: batches waiting for their time to go out, in order.
  std::deque<std::pair<std::chrono::steady_clock::time_point, std::shared_ptr<const std::string>>> delayed;
  boost::asio::steady_timer delay_timer{net.io()};
  bool delay_timer_armed = false;

  // A client connection: receives every sentence, in order; its input is read
  // only to notice that it went away.
  // A client of the output stream: what it sends is ignored.
  struct Session : detail::StreamSession<Session> {
    Session(Impl& o, tcp::socket s) : StreamSession(std::move(s), kMaxClientBacklogBytes, &o.queued_total), owner(o) {}
    Impl& owner;
    void on_bytes(const char*, std::size_t) {}
    void enqueue(const std::shared_ptr<const std::string>& buf) { send(buf); }
    void on_overflow() { ++owner.slow_clients_dropped; }
    void on_gone() { owner.sessions.erase(shared_from_this()); }
  };

  // An SDK client: request lines in, one reply per request, in order. Lines
  // over kSdkMaxLine bytes get an ERR and are skipped up to their terminator.
  struct SdkSession : detail::StreamSession<SdkSession> {
    SdkSession(Impl& o, tcp::socket s) : StreamSession(std::move(s), kMaxSdkBacklogBytes), owner(o) {}
    Impl& owner;
    std::string line;
    bool discarding = false;

    void on_bytes(const char* data, std::size_t n) {
      for (const char ch : std::string_view(data, n)) {
        if (dropped()) return;
        if (ch == '\n' || ch == '\r') {
          if (discarding) discarding = false;
          else if (!line.empty()) reply(owner.handle_sdk(line));
          line.clear();
          continue;
        }
        if (discarding) continue;
        if (line.size() >= kSdkMaxLine) {
          reply(sdk_err("UNKNOWN", "line longer than " + std::to_string(kSdkMaxLine) + " bytes refused"));
          line.clear();
          discarding = true;
          continue;
        }
        line.push_back(ch);
      }
    }
    void reply(std::string text) { send(std::make_shared<const std::string>(std::move(text))); }
    void on_overflow() {}  // a client that does not read its replies: closed
    void on_gone() { owner.sdk_sessions.erase(shared_from_this()); }
  };

  template <class S>
  void accept(tcp::acceptor& a, std::set<std::shared_ptr<S>>& set) {
    detail::accept_clients(a, [this, &set](tcp::socket s) {
      auto session = std::make_shared<S>(*this, std::move(s));
      set.insert(session);
      session->start();
    });
  }

  void flush() {
    std::string batch;
    {
      std::lock_guard lk(out_mu);
      batch.swap(outbox);
      flush_posted = false;
    }
    if (batch.empty()) return;
    auto buf = std::make_shared<const std::string>(std::move(batch));
    const std::int64_t delay_ns = link_delay_ns.load();
    if (delay_ns > 0 || !delayed.empty()) {
      // Behind what is still held, so the order holds when the fault is cleared.
      delayed.emplace_back(std::chrono::steady_clock::now() + std::chrono::nanoseconds(delay_ns), std::move(buf));
      release_delayed();
      return;
    }
    send_to_clients(buf);
  }

  void send_to_clients(const std::shared_ptr<const std::string>& buf) {
    // enqueue() may erase a session: iterate over a copy.
    const auto targets = sessions;
    for (const auto& s : targets) s->enqueue(buf);
  }

  /// Sends the held batches that are due and waits for the next one (io thread).
  void release_delayed() {
    const auto now = std::chrono::steady_clock::now();
    while (!delayed.empty() && delayed.front().first <= now) {
      send_to_clients(delayed.front().second);
      delayed.pop_front();
    }
    if (delayed.empty() || delay_timer_armed) return;
    delay_timer_armed = true;
    delay_timer.expires_at(delayed.front().first);
    delay_timer.async_wait([this](const boost::system::error_code& ec) {
      delay_timer_armed = false;
      if (!ec) release_delayed();
    });
  }

  /// Feeding threads: never block on the network, only on this short lock.
  void deliver(std::string&& text, std::uint64_t sentences) {
    std::lock_guard lk(out_mu);
    if (!running) return;
    if (outbox.size() + text.size() > kMaxOutboxBytes) {
      ++outbox_dropped;
      return;
    }
    outbox.append(text);
    sent += sentences;
    if (!flush_posted) {
      flush_posted = true;
      asio::post(net.io(), [this] { flush(); });
    }
  }

  /// One sentence, with garbage before it when that fault is on; only junk in
  /// its place under the garbage-only fault.
  void send_line(std::string&& line) {
    if (garbage_only.load()) {
      deliver(junk_line_for(line), 0);
      return;
    }
    if (garbage.load()) {
      std::string text = garbage_for(line);
      text += line;
      deliver(std::move(text), 1);
    } else {
      deliver(std::move(line), 1);
    }
  }

  // ── settings (under mu) ──

  std::int64_t own_imu_period() const {
    return active.format == TerminalOutputFormat::Gtimu ? active.period_ns : internal_period_ns;
  }

  /// At an output epoch: a pending SDK change takes effect, all of it.
  void apply_pending() {
    if (!pending) return;
    active = *pending;
    pending.reset();
  }

  // ── SDK (io thread) ──

  std::string handle_sdk(std::string_view line) {
    const SdkParsed p = parse_sdk_request(line);
    if (!p.request) return p.error_reply;
    const SdkRequest& r = *p.request;
    std::lock_guard lk(mu);
    switch (r.command) {
      case SdkCommand::Idn: return sdk_ok("IDN", {kVendor, kModel, cfg.serial_number, kFirmware});
      case SdkCommand::Imu: {
        OutputSettings next = pending.value_or(active);
        next.source = r.source;
        pending = next;
        return sdk_ok("IMU", {std::string(to_string(r.source))});
      }
      case SdkCommand::Output: {
        OutputSettings next = pending.value_or(active);
        next.format = r.format;
        next.rate_hz = r.rate_hz;
        next.period_ns = period_from_rate(r.rate_hz);
        pending = next;
        return sdk_ok("OUTPUT", {std::string(to_string(r.format)), sdk_number(r.rate_hz)});
      }
      case SdkCommand::Status:
        return sdk_ok("STATUS", {std::string(to_string(active.source)), std::string(to_string(active.format)),
                                 sdk_number(active.rate_hz), std::string(to_string(navigator.mode())), std::to_string(sent.load())});
      case SdkCommand::Reset:
        navigator.reset();
        nav_out_valid = false;
        return sdk_ok("RESET");
    }
    return sdk_err("UNKNOWN", "unhandled command");
  }

  // ── navigation (under mu) ──

  /// An increment of the selected IMU: into the navigator, split at output
  /// epochs, with the output sent at each.
  void feed_nav(core::ImuIncrement inc, TerminalImuSource from) {
    if (!(inc.dt_s > 0.0 && inc.dt_s < 1e3) || !inc.dtheta_rad.allFinite() || !inc.dv_mps.allFinite()) {
      navigator.add_imu(inc);  // counted as refused there
      return;
    }
    const auto now = navigator.time();
    core::GpsTimeNs start = inc.t - std::llround(inc.dt_s * 1e9);
    if (now) {
      if (inc.t <= *now) {
        navigator.add_imu(inc);  // stale: counted
        return;
      }
      if (start < *now) {  // overlaps what the navigation has seen (a source switch): keep the new part
        inc = split_increment(inc, *now).second;
        start = *now;
      }
    }
    if (!nav_out_valid || nav_next_out <= start) {
      nav_next_out = next_multiple_after(start, active.period_ns);
      nav_out_valid = true;
    }
    while (inc.t >= nav_next_out) {
      const core::GpsTimeNs epoch = nav_next_out;
      if (inc.t == epoch) {
        navigator.add_imu(inc);
        nav_output_epoch(epoch, from);
        return;
      }
      auto [before, after] = split_increment(inc, epoch);
      navigator.add_imu(before);
      nav_output_epoch(epoch, from);
      inc = after;
    }
    navigator.add_imu(inc);
  }

  /// `from`: the IMU whose increment ends at `epoch`. A pending change of
  /// source takes effect here; the epoch of the IMU just switched away from is
  /// not output (it would carry that IMU's clock into the new source's record).
  void nav_output_epoch(core::GpsTimeNs epoch, TerminalImuSource from) {
    apply_pending();
    nav_next_out = next_multiple_after(epoch, active.period_ns);
    if (active.source != from) return;
    if (active.format == TerminalOutputFormat::Gtimu || epoch % active.period_ns != 0) return;
    if (navigator.time() != epoch) return;  // the increment ending here was refused
    // $GPFPD carries no 1σ: they are worked out for #INSPVAXA and for an observer only.
    const TerminalNavOutput o = navigator.output(observer || active.format != TerminalOutputFormat::Gpfpd);
    if (observer) observer(o);
    if (silent.load()) return;
    if (active.format == TerminalOutputFormat::Gpfpd) {
      send_line(formats::format_gpfpd(o.epoch, gpfpd_status(o.mode)));
    } else {
      formats::InspvaxExtra x;
      x.ins_status = formats::ins_status_for(o.epoch.solution);
      x.pos_type = formats::position_type_for(o.epoch.solution);
      if (o.mode != TerminalNavMode::Aligning) {
        x.sigma_position_enu_m = o.sigma_position_enu_m;
        x.sigma_velocity_enu_mps = o.sigma_velocity_enu_mps;
        // Tilt (ψ about E and N) shared by roll and pitch, whatever the heading; ψ about U is the azimuth.
        const double tilt = std::sqrt(0.5 * o.sigma_attitude_rad.head<2>().squaredNorm());
        x.sigma_pitch_rad = tilt;
        x.sigma_roll_rad = tilt;
        x.sigma_azimuth_rad = o.sigma_attitude_rad.z();
      }
      send_line(formats::format_inspvaxa(o.epoch, x));
    }
  }

  // ── the own IMU (physics) ──

  void restart_accumulation(core::GpsTimeNs t) {
    sum_omega_dt.setZero();
    sum_f_dt.setZero();
    covered_ns = 0;
    accum_start = t;
    imu_period_ns = own_imu_period();
    // Epochs are whole multiples of the period in GPS time.
    next_epoch = next_multiple_after(t, imu_period_ns);
  }

  void on_motion(const PlateMotion& m) {
    std::lock_guard lk(mu);
    const double dt_ns_f = m.dt_s * 1e9;
    if (!(dt_ns_f >= 1.0 && dt_ns_f < 1e12) || !m.C_plate_n.allFinite() || !m.omega_np_p_radps.allFinite()) {
      // A step the sensor cannot make sense of: never average across it.
      have_prev = false;
      return;
    }
    const core::GpsTimeNs t1 = m.t;
    if (!powered_on) {
      synth = core::ImuSynthesizer(cfg.imu, power_on_seed(cfg.seed, t1));
      powered_on = true;
    }
    core::GpsTimeNs t0 = t1 - std::llround(dt_ns_f);
    if (have_prev && std::llabs(t0 - prev_t1) <= kContinuityToleranceNs) t0 = prev_t1;
    else restart_accumulation(t0);
    have_prev = true;
    prev_t1 = t1;
    if (t1 <= t0) return;

    // True body rate and specific force over this step (sensor at the rotation centre).
    const Eigen::Matrix3d C_b_p = core::C_b_plate(mount);
    const Eigen::Vector3d omega_ib_b = C_b_p.transpose() * (m.omega_np_p_radps + m.C_plate_n.transpose() * omega_ie_n);
    const Eigen::Vector3d f_b = (m.C_plate_n * C_b_p).transpose() * Eigen::Vector3d(0.0, 0.0, gravity_mps2);

    core::GpsTimeNs t = t0;
    while (t < t1) {
      const core::GpsTimeNs seg_end = std::min(t1, next_epoch);
      const double w = static_cast<double>(seg_end - t) * 1e-9;
      sum_omega_dt += omega_ib_b * w;
      sum_f_dt += f_b * w;
      covered_ns += seg_end - t;
      t = seg_end;
      if (t == next_epoch) {
        sample(next_epoch);
        restart_accumulation(next_epoch);
      }
    }
  }

  /// The own IMU's sample of the interval ending at `epoch`.
  void sample(core::GpsTimeNs epoch) {
    if (covered_ns <= 0) return;
    const bool full = accum_start == epoch - imu_period_ns;
    // The sensor keeps sensing while silent, so the noise sequence depends on time only.
    const core::ImuIncrement inc = synth.sample(epoch, static_cast<double>(covered_ns) * 1e-9, sum_omega_dt, sum_f_dt);
    if (active.source == TerminalImuSource::Internal) feed_nav(inc, TerminalImuSource::Internal);
    if (epoch % active.period_ns != 0) return;  // not an output epoch
    const bool was_gtimu = active.format == TerminalOutputFormat::Gtimu;
    const std::int64_t sampled_period = imu_period_ns;
    apply_pending();
    // Only an interval of the output period, covered from its start, is a sample;
    // the first, partial one after a (re)start or a change of rate is not.
    if (!was_gtimu || active.format != TerminalOutputFormat::Gtimu || !full || sampled_period != active.period_ns) return;
    if (silent.load()) return;
    core::ImuSample s = core::to_imu_sample(inc);
    s.temperature_c = cfg.temperature_c;
    send_line(formats::format_gtimu(s));
  }

  /// One piece of junk to put before `line` (half of the time nothing): bytes
  /// and broken sentences of the kinds a real serial link produces. Each piece
  /// either ends in a newline or is followed by the next sentence's '$' or '#',
  /// so the good sentences themselves are never damaged.
  std::string garbage_for(const std::string& line) {
    std::uniform_int_distribution<int> kind(0, 9);
    return junk_of_kind(kind(garbage_rng), line);
  }

  /// One junk line to send instead of `line` (the garbage-only fault): one of
  /// the kinds of garbage_for, never nothing, always ending in a newline so
  /// each is a line of its own.
  std::string junk_line_for(const std::string& line) {
    std::uniform_int_distribution<int> kind(0, 4);
    std::string junk = junk_of_kind(kind(garbage_rng), line);
    if (junk.empty() || junk.back() != '\n') junk += "\r\n";
    return junk;
  }

  /// Junk of kind `k` (0…4 as below; any other: nothing) made from `line`.
  std::string junk_of_kind(int k, const std::string& line) {
    const auto star = line.find('*');
    switch (k) {
      case 0: {  // random bytes, shorter than any line cap
        std::uniform_int_distribution<int> len(1, 48), byte(0, 255);
        std::string junk(static_cast<std::size_t>(len(garbage_rng)), '\0');
        for (auto& ch : junk) ch = static_cast<char>(byte(garbage_rng));
        return junk;
      }
      case 1: {  // one character changed: checksum mismatch
        std::string bad = line;
        std::uniform_int_distribution<std::size_t> pos(7, star - 1);
        const std::size_t p = pos(garbage_rng);
        bad[p] = bad[p] == '7' ? '3' : '7';
        return bad;
      }
      case 2: {  // cut short: no checksum
        std::uniform_int_distribution<std::size_t> cut(2, star - 1);
        return line.substr(0, cut(garbage_rng)) + "\r\n";
      }
      case 3:  // one field too many, valid checksum
        if (line.front() == '#') return formats::novatel_frame(line.substr(1, star - 1) + ",0");
        return formats::nmea_frame(line.substr(1, star - 1) + ",0");
      case 4:  // a sentence this terminal does not define, valid checksum
        if (line.front() == '#') return formats::novatel_frame("XYZA" + line.substr(9, star - 9));
        return formats::nmea_frame("GTXYZ" + line.substr(6, star - 6));
      default: return {};
    }
  }

  // ── lifecycle ──

  void start() {
    if (net.running()) throw std::runtime_error("virtual terminal: already started");
    net.prepare();
    const int port = detail::listen_on(acceptor, cfg.host, cfg.port, "virtual terminal", "output port");
    try {
      bound_sdk_port = detail::listen_on(sdk_acceptor, cfg.host, cfg.sdk_port, "virtual terminal", "SDK port");
    } catch (...) {
      boost::system::error_code ignored;
      acceptor.close(ignored);
      throw;
    }
    bound_port = port;
    {
      std::lock_guard lk(out_mu);
      outbox.clear();
      flush_posted = false;
      running = true;
    }
    accept(acceptor, sessions);
    accept(sdk_acceptor, sdk_sessions);
    net.start();
  }

  void stop() noexcept {
    {
      std::lock_guard lk(out_mu);
      running = false;
    }
    if (!net.running()) return;
    // Stop accepting, let every client receive what is queued, then FIN.
    net.stop([this] {
      boost::system::error_code ignored;
      acceptor.close(ignored);
      sdk_acceptor.close(ignored);
      delay_timer.cancel();  // what a lagging link still holds is lost with the link
      delayed.clear();
      const auto all = sessions;
      for (const auto& s : all) s->begin_close();
      const auto sdk = sdk_sessions;
      for (const auto& s : sdk) s->drop();
    });
    sessions.clear();  // the io thread is gone: safe to drop what is left
    sdk_sessions.clear();
    delayed.clear();
    delay_timer_armed = false;
    boost::system::error_code ignored;
    acceptor.close(ignored);
    sdk_acceptor.close(ignored);
  }
};

VirtualTerminal::VirtualTerminal(VirtualTerminalConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}
VirtualTerminal::~VirtualTerminal() { stop(); }

void VirtualTerminal::start() { impl_->start(); }
void VirtualTerminal::stop() noexcept { impl_->stop(); }
int VirtualTerminal::port() const {
  const int p = impl_->bound_port.load();
  return p != 0 ? p : impl_->cfg.port;
}
std::string VirtualTerminal::endpoint() const { return impl_->cfg.host + ":" + std::to_string(port()); }
int VirtualTerminal::sdk_port() const {
  const int p = impl_->bound_sdk_port.load();
  return p != 0 ? p : impl_->cfg.sdk_port;
}
std::string VirtualTerminal::sdk_endpoint() const { return impl_->cfg.host + ":" + std::to_string(sdk_port()); }

void VirtualTerminal::on_plate_motion(const PlateMotion& m) { impl_->on_motion(m); }

void VirtualTerminal::set_mounting(core::AxisUp o) {
  std::lock_guard lk(impl_->mu);
  if (o == impl_->mount) return;
  impl_->mount = o;
  // A sample must not average two mountings: start a fresh interval now; the
  // next full interval is the next sample.
  if (impl_->have_prev) impl_->restart_accumulation(impl_->prev_t1);
}

core::AxisUp VirtualTerminal::mounting() const {
  std::lock_guard lk(impl_->mu);
  return impl_->mount;
}

void VirtualTerminal::on_external_imu(const core::ImuIncrement& inc) {
  std::lock_guard lk(impl_->mu);
  if (impl_->active.source == TerminalImuSource::External) impl_->feed_nav(inc, TerminalImuSource::External);
}

void VirtualTerminal::on_gnss(const GnssObservation& obs) {
  std::lock_guard lk(impl_->mu);
  impl_->navigator.add_gnss(obs);
}

SimulatorFeed VirtualTerminal::feed() {
  SimulatorFeed f;
  f.imu = [this](const core::ImuIncrement& inc) { on_external_imu(inc); };
  f.gnss = [this](const GnssObservation& obs) { on_gnss(obs); };
  f.backlog_bytes = [this] {
    std::size_t n = impl_->queued_total.load();
    std::lock_guard lk(impl_->out_mu);
    return n + impl_->outbox.size();
  };
  return f;
}

const VirtualTerminalConfig& VirtualTerminal::config() const { return impl_->cfg; }
std::uint64_t VirtualTerminal::sentences_sent() const { return impl_->sent.load(); }

TerminalImuSource VirtualTerminal::imu_source() const {
  std::lock_guard lk(impl_->mu);
  return impl_->active.source;
}
TerminalOutputFormat VirtualTerminal::output_format() const {
  std::lock_guard lk(impl_->mu);
  return impl_->active.format;
}
double VirtualTerminal::output_rate_hz() const {
  std::lock_guard lk(impl_->mu);
  return impl_->active.rate_hz;
}
TerminalNavOutput VirtualTerminal::nav_output() const {
  std::lock_guard lk(impl_->mu);
  return impl_->navigator.output();
}
TerminalNavMode VirtualTerminal::nav_mode() const {
  std::lock_guard lk(impl_->mu);
  return impl_->navigator.mode();
}
void VirtualTerminal::set_nav_output_observer(std::function<void(const TerminalNavOutput&)> observer) {
  std::lock_guard lk(impl_->mu);
  impl_->observer = std::move(observer);
}

void VirtualTerminal::set_silent(bool silent) { impl_->silent = silent; }
void VirtualTerminal::set_garbage(bool garbage) { impl_->garbage = garbage; }
void VirtualTerminal::set_garbage_only(bool garbage_only) { impl_->garbage_only = garbage_only; }
void VirtualTerminal::set_link_delay(std::chrono::nanoseconds delay) {
  if (delay.count() < 0) throw std::invalid_argument("virtual terminal: a link delay cannot be negative");
  impl_->link_delay_ns = delay.count();
}

}  // namespace navcal::drivers::emulators
