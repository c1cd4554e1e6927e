#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/formats/json_text.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <charconv>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>
#include <thread>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/random.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/gsim_imu_frame.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "asio_server.hpp"

namespace navcal::drivers::emulators {

namespace asio = boost::asio;
using asio::ip::tcp;
using nlohmann::json;

namespace {

constexpr std::size_t kMaxRequestBytes = 1u << 20;        // one request line
constexpr std::size_t kMaxClientBacklogBytes = 64u << 20;  // per client, then it is dropped (counted)
constexpr std::size_t kMaxOutboxBytes = 32u << 20;         // producer → io thread; the producer waits beyond it
constexpr std::size_t kMaxItemsPerBatch = 20000;           // items produced under one lock
constexpr double kBatchQuantum_s = 0.001;                  // real time between batches
// Back-pressure: while more than this waits to be sent (to this simulator's
// clients, and by the terminal it feeds), the producer waits for the readers
// (up to kBackpressureWait at a time; a client that stops reading is dropped
// at its backlog limit instead). Scenario time then runs behind the clock:
// what the clients have seen is what has happened.
constexpr std::size_t kBackpressureBytes = 1u << 20;
constexpr auto kBackpressureWait = std::chrono::seconds(5);
constexpr double kNominalCn0_dBHz = 45.0;
constexpr double kTrackingThreshold_dB = -15.0;
constexpr double kPowerMin_dB = -40.0, kPowerMax_dB = 60.0;
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

enum GnssSystem { kGps = 0, kBds = 1, kGlonass = 2, kGalileo = 3 };
constexpr const char* kSystemNames[4] = {"GPS", "BDS", "GLONASS", "GALILEO"};
constexpr char kSystemLetters[4] = {'G', 'C', 'R', 'E'};
constexpr int kMaxPrn[4] = {32, 63, 24, 36};
// The fixed sky (gsim_emulator.hpp): visible PRNs per system.
const std::vector<int> kVisible[4] = {
    {2, 5, 7, 9, 13, 15, 20, 24, 29},
    {1, 3, 6, 8, 11, 14, 19, 22, 27, 33},
    {1, 7, 8, 14, 17, 22, 23},
    {2, 7, 11, 19, 24, 30, 33, 36},
};

std::string sat_id(int sys, int prn) {
  std::string s(1, kSystemLetters[sys]);
  if (prn < 10) s += '0';
  return s + std::to_string(prn);
}

/// "G05" → (system, prn); nullopt when not a satellite of a known system.
std::optional<std::pair<int, int>> parse_sat_id(const std::string& s) {
  if (s.size() < 2 || s.size() > 3) return std::nullopt;
  int sys = -1;
  for (int i = 0; i < 4; ++i)
    if (s[0] == kSystemLetters[i]) sys = i;
  if (sys < 0) return std::nullopt;
  int prn = 0;
  for (std::size_t i = 1; i < s.size(); ++i) {
    if (s[i] < '0' || s[i] > '9') return std::nullopt;
    prn = prn * 10 + (s[i] - '0');
  }
  if (prn < 1 || prn > kMaxPrn[sys]) return std::nullopt;
  return std::make_pair(sys, prn);
}

struct Sky {
  std::array<bool, 4> system_on{true, true, true, true};
  std::set<std::string> satellites_off;
  double power_offset_db = 0.0;

  int satellites_used() const {
    if (power_offset_db < kTrackingThreshold_dB) return 0;
    int n = 0;
    for (int s = 0; s < 4; ++s)
      if (system_on[static_cast<std::size_t>(s)])
        for (int prn : kVisible[s])
          if (!satellites_off.count(sat_id(s, prn))) ++n;
    return n;
  }
  static double pdop(int n) { return n >= 4 ? 2.0 * std::sqrt(8.0 / n) : std::numeric_limits<double>::quiet_NaN(); }
  /// Position/velocity σ multiplier of the power model.
  double sigma_scale() const { return power_offset_db >= 0.0 ? 1.0 : std::pow(10.0, -power_offset_db / 20.0); }
};

void append_double(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
void append_int(std::string& out, std::int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

/// A request the emulator cannot execute: the reply's error text.
struct BadRequest : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string fmt_num(double v) {
  std::string s;
  append_double(s, v);
  return s;
}

/// Typed access to a request's arguments; every problem is a BadRequest naming the field.
struct Args {
  const json& j;
  std::string cmd;

  void allow(std::initializer_list<const char*> keys) const {
    for (const auto& [k, _] : j.items()) {
      if (k == "id" || k == "cmd") continue;
      bool ok = false;
      std::string list;
      for (const char* a : keys) {
        ok = ok || k == a;
        list += (list.empty() ? "" : ", ") + std::string(a);
      }
      if (!ok)
        throw BadRequest(cmd + ": unknown field '" + k + "'" + (list.empty() ? " (takes no arguments)" : " (expected: " + list + ")"));
    }
  }
  bool has(const char* k) const { return j.contains(k); }
  double number(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_number()) throw BadRequest(cmd + ": " + k + " must be a number, got " + v.dump());
    const double d = v.get<double>();
    if (!std::isfinite(d)) throw BadRequest(cmd + ": " + k + " must be finite");
    return d;
  }
  double number_in(const char* k, double lo, double hi, const char* unit) const {
    const double d = number(k);
    if (!(d >= lo && d <= hi))
      throw BadRequest(cmd + ": " + k + " " + fmt_num(d) + " is outside " + fmt_num(lo) + "…" + fmt_num(hi) + " " + unit);
    return d;
  }
  std::int64_t integer(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_number_integer()) throw BadRequest(cmd + ": " + k + " must be an integer, got " + v.dump());
    if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(kNever))
      throw BadRequest(cmd + ": " + k + " is too large");
    return v.get<std::int64_t>();
  }
  std::uint64_t unsigned_integer(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_number_unsigned()) throw BadRequest(cmd + ": " + k + " must be a non-negative integer, got " + v.dump());
    return v.get<std::uint64_t>();
  }
  std::string string(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_string()) throw BadRequest(cmd + ": " + k + " must be a string, got " + v.dump());
    return v.get<std::string>();
  }
  bool boolean(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_boolean()) throw BadRequest(cmd + ": " + k + " must be true or false, got " + v.dump());
    return v.get<bool>();
  }
  const json& object(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_object()) throw BadRequest(cmd + ": " + k + " must be a JSON object");
    return v;
  }
  Eigen::Vector3d vec3(const char* k) const {
    const json& v = j.at(k);
    if (!v.is_array() || v.size() != 3) throw BadRequest(cmd + ": " + k + " must be an array of 3 numbers");
    Eigen::Vector3d out;
    for (std::size_t i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        throw BadRequest(cmd + ": " + k + "[" + std::to_string(i) + "] must be a finite number");
      out[static_cast<Eigen::Index>(i)] = v[i].get<double>();
    }
    return out;
  }
};

/// The longest $GTIMU line for |ω| < 1000 °/s, |f| < 100 g, any time tag up to week 9999.
std::size_t longest_gtimu_line() {
  core::ImuSample s;
  s.device_time_ns = core::gps_time_from_week_tow(9999, 604799.0001);  // four TOW decimals
  s.gyro_radps = Eigen::Vector3d::Constant(core::dps_to_radps(-999.9999));
  s.accel_mps2 = Eigen::Vector3d::Constant(-99.9999 * core::kStandardGravity_mps2);
  s.temperature_c = std::numeric_limits<double>::quiet_NaN();
  return formats::format_gtimu(s).size();
}

std::string state_list(std::initializer_list<SimState> states) {
  std::string out;
  std::size_t i = 0;
  for (SimState s : states) {
    if (i > 0) out += (i + 1 == states.size()) ? " or " : ", ";
    out += to_string(s);
    ++i;
  }
  return out;
}

}  // namespace

// ───────────────────────────────────── the emulator ─────────────────────────────────────

struct GsimEmulator::Impl {
  struct Session;
  /// Bytes queued in every session (first: it outlives them).
  std::atomic<std::size_t> queued_total{0};

  Impl(GsimEmulatorConfig c, std::shared_ptr<const VirtualClock> clk)
      : cfg(std::move(c)), clock(std::move(clk)), gtimu_line_bytes(longest_gtimu_line()) {
    if (!clock) throw std::invalid_argument("GSIM emulator: a clock is required");
    if (cfg.port < 0 || cfg.port > 65535) throw std::invalid_argument("GSIM emulator: port must be within 0…65535");
    if (cfg.imu_port < -1 || cfg.imu_port > 65535) throw std::invalid_argument("GSIM emulator: imu_port must be within −1…65535");
    if (!(cfg.truth_rate_hz >= 1.0 && cfg.truth_rate_hz <= 2000.0))
      throw std::invalid_argument("GSIM emulator: truth rate must be within 1…2000 Hz");
  }

  const GsimEmulatorConfig cfg;
  const std::shared_ptr<const VirtualClock> clock;
  const std::size_t gtimu_line_bytes;
  SimulatorFeed feed;
  std::function<void(const core::NavEpoch&)> truth_handler;

  // ── simulator state (mu) ──
  /// The scenario's epochs for the truth stream and for the IMU. At the same
  /// rate they are the same epochs, generated once (the trajectory is most of
  /// the producer's work) and handed to each stream in order from a short
  /// queue, as the IMU may run an epoch ahead of the truth or behind it by its
  /// sync delay; at different rates each stream has its own generator.
  class Epochs {
   public:
    Epochs(const core::Scenario& s, double truth_rate, double imu_rate) : truth_gen_(s, truth_rate) {
      if (imu_rate != truth_rate) imu_gen_.emplace(s, imu_rate);
    }
    bool next_truth(core::TruthEpoch& e) { return imu_gen_ ? truth_gen_.next(e) : take(0, e); }
    bool next_imu(core::TruthEpoch& e) { return imu_gen_ ? imu_gen_->next(e) : take(1, e); }

   private:
    /// The next shared epoch for stream `who` (0 truth, 1 IMU); false past the end.
    bool take(int who, core::TruthEpoch& e) {
      const std::size_t i = taken_[who] - base_;
      if (i == queue_.size()) {
        core::TruthEpoch next;
        if (!truth_gen_.next(next)) return false;
        queue_.push_back(next);
      }
      e = queue_[i];
      ++taken_[who];
      while (!queue_.empty() && std::min(taken_[0], taken_[1]) > base_) {
        queue_.pop_front();
        ++base_;
      }
      return true;
    }
    core::TruthGenerator truth_gen_;
    std::optional<core::TruthGenerator> imu_gen_;
    std::deque<core::TruthEpoch> queue_;
    std::size_t base_ = 0;
    std::size_t taken_[2] = {0, 0};
  };

  /// One armed or running scenario: the producer's working set.
  struct Run {
    Run(const core::Scenario& s, double truth_rate, const SimImuConfig& i, const SimGnssConfig& g)
        : epochs(s, truth_rate, i.rate_hz), synth(i.model, i.seed), imu(i), gnss(g), gnss_noise(g.seed) {}
    Epochs epochs;
    core::ImuSynthesizer synth;
    SimImuConfig imu;
    SimGnssConfig gnss;
    core::NormalStream gnss_noise;
    Eigen::Vector3d gm_error = Eigen::Vector3d::Zero();
    bool gm_started = false;
    core::GpsTimeNs start = 0, end = 0, clock_origin = 0;
    core::GpsTimeNs produced = 0;  ///< every item up to this scenario time has been produced
    std::int64_t gnss_period_ns = 0, delay_ns = 0;
    bool have_truth = false, have_imu = false;
    core::TruthEpoch truth, imu_epoch;
    core::ImuIncrement imu_inc;
    core::GpsTimeNs next_pps = kNever;
    std::uint32_t imu_sequence = 0;
    core::GpsTimeNs line_free = std::numeric_limits<std::int64_t>::min();
    std::deque<std::pair<core::GpsTimeNs, std::string>> serial;  ///< bytes in flight on the IMU line
  };

  mutable std::mutex mu;
  std::condition_variable cv;
  SimState state = SimState::None;
  std::optional<core::Scenario> scenario;
  SimImuConfig imu_cfg;
  SimGnssConfig gnss_cfg;
  Sky sky;
  /// The sky as it changed during the run, by scenario time: a fix uses the
  /// sky in effect at its own time tag, however far the producer is behind
  /// the clock. front() is in effect; the producer drops what it has passed.
  std::deque<std::pair<core::GpsTimeNs, Sky>> sky_changes;
  /// SIGNAL changes timed for a scenario time ahead ("at_ns"), in time order;
  /// the producer applies each when the scenario reaches it.
  struct TimedSignal {
    core::GpsTimeNs at = 0;
    std::string system, satellite;
    bool on = false;
  };
  std::deque<TimedSignal> timed_signals;
  std::atomic<core::GpsTimeNs> next_timed_signal{std::numeric_limits<core::GpsTimeNs>::max()};
  std::unique_ptr<Run> run;
  core::GpsTimeNs sim_time = 0;
  std::string last_error;
  bool quit = false;
  GsimEmulatorCounters count;

  std::mutex produce_mu;  ///< held by the producer over a batch, and by changes that take effect now (hold_producer)

  std::atomic<bool> stall{false}, corrupt{false}, end_early{false};
  /// A state change wants produce_mu: the producer stops waiting for the io
  /// thread and ends its batch (the io thread may be the one asking).
  std::atomic<bool> interrupt{false};
  std::mt19937_64 garbage_rng{0x5EEDu};  // io thread only

  // ── producer → io thread ──
  enum Kind : std::uint8_t { kState = 0, kPps = 1, kTruth = 2, kGnss = 3 };
  struct Seg {
    Kind kind;
    std::size_t off, len;
  };
  std::mutex out_mu;
  std::condition_variable out_cv;
  std::string out_text, out_imu;
  std::vector<Seg> out_segs;
  bool flush_posted = false, serving = false;

  // ── network (io thread) ──
  detail::IoThread net;
  tcp::acceptor acceptor{net.io()}, imu_acceptor{net.io()};
  std::set<std::shared_ptr<Session>> sessions;
  std::thread producer;
  std::atomic<int> bound_port{0}, bound_imu_port{0};

  // A client of the control port (requests in, replies and subscribed events
  // out) or of the IMU output port (the stream only; what it sends is ignored).
  struct Session : detail::StreamSession<Session> {
    Session(Impl& o, tcp::socket s, bool ctl)
        : StreamSession(std::move(s), kMaxClientBacklogBytes, &o.queued_total), owner(o), control(ctl) {}
    Impl& owner;
    const bool control;
    bool sub_truth = false, sub_pps = false, sub_gnss = false;
    bool discarding = false;
    std::string line;

    void on_bytes(const char* data, std::size_t n) {
      if (!control) return;
      for (std::size_t i = 0; i < n; ++i) {
        const char c = data[i];
        if (c == '\n') {
          if (discarding) {
            discarding = false;
            owner.reply_error(*this, json(), "request line longer than " + std::to_string(kMaxRequestBytes) + " bytes (dropped)");
          } else {
            if (!line.empty() && line.back() == '\r') line.pop_back();
            if (!line.empty()) owner.on_request(*this, line);
          }
          line.clear();
          if (dropped()) return;
        } else if (!discarding) {
          line.push_back(c);
          if (line.size() > kMaxRequestBytes) {
            line.clear();
            discarding = true;
          }
        }
      }
    }
    /// A reply or event; with the corrupt-frames fault a garbage line goes first.
    void enqueue(std::shared_ptr<const std::string> buf) {
      if (closing()) return;
      if (control && owner.corrupt.load()) {
        std::string junk = owner.garbage_line();
        if (!junk.empty()) send(std::make_shared<const std::string>(std::move(junk)));
      }
      send(std::move(buf));
    }
    void on_overflow() {
      std::lock_guard lk(owner.mu);
      ++owner.count.slow_clients_dropped;
    }
    void on_gone() { owner.sessions.erase(shared_from_this()); }
  };

  /// CorruptFrames: half of the time one line of junk, always newline-terminated,
  /// so the good lines around it are never damaged.
  std::string garbage_line() {
    std::uniform_int_distribution<int> kind(0, 5);
    switch (kind(garbage_rng)) {
      case 0: {
        std::uniform_int_distribution<int> len(1, 40), byte(0, 255);
        std::string s(static_cast<std::size_t>(len(garbage_rng)), '\0');
        for (auto& ch : s) {
          ch = static_cast<char>(byte(garbage_rng));
          if (ch == '\n') ch = '~';
        }
        return s + "\n";
      }
      case 1: return "{\"id\": 7, \"ok\": tr\n";            // cut short
      case 2: return "[1, 2, 3]\n";                          // JSON, but not an object
      default: return {};
    }
  }

  // ── replies (io thread) ──

  std::string state_name() const {
    std::lock_guard lk(mu);
    return std::string(to_string(state));
  }

  void send(Session& s, const json& j) {
    auto text = std::make_shared<std::string>(j.dump(-1, ' ', false, json::error_handler_t::replace));
    text->push_back('\n');
    s.enqueue(std::move(text));
  }
  void reply_error(Session& s, const json& id, const std::string& what) {
    {
      std::lock_guard lk(mu);
      ++count.errors;
    }
    send(s, json{{"id", id}, {"ok", false}, {"state", state_name()}, {"error", what}});
  }

  void on_request(Session& s, const std::string& text) {
    if (stall.load()) return;  // a hung simulator: the request is neither executed nor answered
    {
      std::lock_guard lk(mu);
      ++count.requests;
    }
    json j;
    try {
      j = formats::parse_json_text(text, {.max_depth = 16, .max_bytes = text.size()});
    } catch (const formats::JsonTextError& e) {
      reply_error(s, json(), std::string("malformed JSON: ") + e.what());
      return;
    }
    if (!j.is_object()) {
      reply_error(s, json(), "a request must be a JSON object {\"id\", \"cmd\", …}");
      return;
    }
    json id = j.contains("id") ? j["id"] : json();
    if (!j.contains("id") || !(id.is_number() || id.is_string())) {
      reply_error(s, json(), "a request needs an \"id\" (number or string)");
      return;
    }
    if (!j.contains("cmd") || !j["cmd"].is_string()) {
      reply_error(s, id, "a request needs a \"cmd\" string (IDN, STATUS, LOAD, IMU_CONFIG, GNSS_CONFIG, ARM, RUN, STOP, SIGNAL, POWER, GET_TIME, SUBSCRIBE)");
      return;
    }
    const std::string cmd = j["cmd"].get<std::string>();
    try {
      json data = execute(s, Args{j, cmd});
      send(s, json{{"id", id}, {"ok", true}, {"state", state_name()}, {"data", std::move(data)}});
    } catch (const BadRequest& e) {
      reply_error(s, id, e.what());
    } catch (const formats::ScenarioJsonError& e) {
      reply_error(s, id, e.what());
    } catch (const std::exception& e) {
      reply_error(s, id, cmd + ": " + e.what());
    }
  }

  void require_state(const std::string& cmd, std::initializer_list<SimState> allowed) const {
    // Caller holds mu.
    for (SimState a : allowed)
      if (state == a) return;
    throw BadRequest(cmd + " needs state " + state_list(allowed) + ", simulator is " + std::string(to_string(state)));
  }

  json execute(Session& s, const Args& a) {
    const std::string& cmd = a.cmd;
    if (cmd == "IDN") {
      a.allow({});
      return json{{"idn", cfg.idn}};
    }
    if (cmd == "STATUS") {
      a.allow({});
      const SimStatus st = status();
      std::lock_guard lk(mu);
      return json{{"state", to_string(st.state)},
                  {"code", static_cast<int>(st.state)},
                  {"t_ns", st.sim_time},
                  {"start_ns", st.scenario_start},
                  {"duration_s", st.scenario_duration_s},
                  {"systems", {{"GPS", st.gps_on}, {"BDS", st.bds_on}, {"GLONASS", st.glonass_on}, {"GALILEO", st.galileo_on}}},
                  {"satellites_off", st.satellites_off},
                  {"power_offset_db", st.power_offset_db},
                  {"satellites", st.satellites},
                  {"pdop", std::isfinite(st.pdop) ? json(st.pdop) : json()},
                  {"last_error", last_error}};
    }
    if (cmd == "GET_TIME") {
      a.allow({});
      const core::GpsTimeNs t = current_time();
      const auto wt = core::week_tow_from_gps_time(t);
      return json{{"t_ns", t}, {"gps_week", wt.week}, {"gps_tow_s", wt.tow_s}};
    }
    if (cmd == "SUBSCRIBE") {
      a.allow({"truth", "pps", "gnss"});
      if (a.has("truth")) s.sub_truth = a.boolean("truth");
      if (a.has("pps")) s.sub_pps = a.boolean("pps");
      if (a.has("gnss")) s.sub_gnss = a.boolean("gnss");
      return json{{"truth", s.sub_truth}, {"pps", s.sub_pps}, {"gnss", s.sub_gnss}};
    }
    if (cmd == "LOAD") return cmd_load(a);
    if (cmd == "IMU_CONFIG") return cmd_imu_config(a);
    if (cmd == "GNSS_CONFIG") return cmd_gnss_config(a);
    if (cmd == "ARM") return cmd_arm(a);
    if (cmd == "RUN") return cmd_run(a);
    if (cmd == "STOP") {
      a.allow({});
      stop_scenario("stopped by STOP");
      return json::object();
    }
    if (cmd == "SIGNAL") return cmd_signal(a);
    if (cmd == "POWER") {
      a.allow({"offset_db"});
      if (!a.has("offset_db")) throw BadRequest("POWER: offset_db is missing");
      const double db = a.number_in("offset_db", kPowerMin_dB, kPowerMax_dB, "dB (−170…−70 dBm about the nominal −130 dBm)");
      const auto plk = hold_producer();
      std::lock_guard lk(mu);
      sky.power_offset_db = db;
      note_sky_change_locked();
      return json{{"offset_db", db}, {"cn0_dbhz", kNominalCn0_dBHz + db}, {"satellites", sky.satellites_used()}};
    }
    throw BadRequest("unknown command '" + cmd +
                     "' (expected IDN, STATUS, LOAD, IMU_CONFIG, GNSS_CONFIG, ARM, RUN, STOP, SIGNAL, POWER, GET_TIME, SUBSCRIBE)");
  }

  json cmd_load(const Args& a) {
    a.allow({"scenario", "start_ns"});
    if (!a.has("scenario")) throw BadRequest("LOAD: scenario is missing (an S.json object)");
    const json& sj = a.object("scenario");
    std::optional<core::GpsTimeNs> start;
    if (a.has("start_ns")) {
      start = a.integer("start_ns");
      if (*start < 0) throw BadRequest("LOAD: start_ns must be ≥ 0 (ns since the GPS epoch)");
    }
    {
      std::lock_guard lk(mu);
      require_state("LOAD", {SimState::None, SimState::Ready, SimState::Ended});
    }
    core::Scenario sc = formats::scenario_from_json(sj.dump(), "LOAD scenario");
    if (start) sc.start = *start;
    // Conditions that depend on the path (leaving the height range, reaching a
    // pole) only show while generating: a coarse dry run finds them now.
    try {
      core::TruthGenerator dry(sc, 10.0);
      core::TruthEpoch e;
      while (dry.next(e)) {
      }
    } catch (const std::invalid_argument& e) {
      throw BadRequest(std::string("LOAD scenario: ") + e.what());
    }
    set_state(SimState::Loading);
    {
      std::lock_guard lk(mu);
      scenario = sc;
      sim_time = sc.start;
      sky = Sky{};  // a fresh scenario starts with its nominal RF
      last_error.clear();
    }
    set_state(SimState::Ready);
    return json{{"start_ns", sc.start}, {"duration_s", core::scenario_duration_s(sc)}, {"segments", sc.segments.size()}};
  }

  json cmd_imu_config(const Args& a) {
    a.allow({"rate_hz", "format", "baud", "error_model", "seed", "mounting", "sync_delay_us"});
    SimImuConfig c;
    if (a.has("rate_hz")) c.rate_hz = a.number_in("rate_hz", 1.0, 2000.0, "Hz");
    if (a.has("format")) {
      const std::string f = a.string("format");
      const auto p = parse_sim_imu_format(f);
      if (!p) throw BadRequest("IMU_CONFIG: format '" + f + "' is not one of gtimu, binary");
      c.format = *p;
    }
    if (a.has("baud")) {
      const std::int64_t b = a.integer("baud");
      if (b < 9600 || b > 921600) throw BadRequest("IMU_CONFIG: baud " + std::to_string(b) + " is outside 9600…921600");
      c.baud = static_cast<int>(b);
    }
    std::optional<std::uint64_t> model_seed;
    if (a.has("error_model")) c.model = formats::imu_error_model_from_json(a.object("error_model").dump(), "IMU_CONFIG error_model", model_seed);
    if (model_seed) c.seed = *model_seed;
    if (a.has("seed")) c.seed = a.unsigned_integer("seed");
    if (a.has("mounting")) {
      const json& m = a.j.at("mounting");
      if (!m.is_array() || m.size() != 3) throw BadRequest("IMU_CONFIG: mounting must be 3 rows of 3 numbers (C_b_s)");
      for (std::size_t r = 0; r < 3; ++r) {
        if (!m[r].is_array() || m[r].size() != 3) throw BadRequest("IMU_CONFIG: mounting must be 3 rows of 3 numbers (C_b_s)");
        for (std::size_t k = 0; k < 3; ++k) {
          if (!m[r][k].is_number() || !std::isfinite(m[r][k].get<double>()))
            throw BadRequest("IMU_CONFIG: mounting[" + std::to_string(r) + "][" + std::to_string(k) + "] must be a finite number");
          c.C_b_s(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(k)) = m[r][k].get<double>();
        }
      }
      const double ortho = (c.C_b_s.transpose() * c.C_b_s - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
      const double det = c.C_b_s.determinant();
      if (ortho > 1e-6)
        throw BadRequest("IMU_CONFIG: mounting is not a rotation (not orthonormal: |MᵀM − I| reaches " + fmt_num(ortho) + ", limit 1e-6)");
      if (!(std::abs(det - 1.0) <= 1e-6))
        throw BadRequest("IMU_CONFIG: mounting is not a rotation (determinant " + fmt_num(det) + ", must be +1: a reflection swaps handedness)");
    }
    if (a.has("sync_delay_us")) c.sync_delay_s = a.number_in("sync_delay_us", -1000.0, 1000.0, "µs (Table 2)") * 1e-6;
    const std::size_t frame = c.format == SimImuFormat::Binary ? formats::kGsimImuFrameSize : gtimu_line_bytes;
    const double max_rate = static_cast<double>(c.baud) / 10.0 / static_cast<double>(frame);
    if (c.rate_hz > max_rate)
      throw BadRequest("IMU_CONFIG: " + std::to_string(c.baud) + " baud carries at most " + std::to_string(static_cast<int>(max_rate)) + " " +
                       std::string(to_string(c.format)) + " frames/s (" + std::to_string(frame) + " bytes, 10 bits a byte); rate_hz " +
                       fmt_num(c.rate_hz) + " needs " + std::to_string(static_cast<long>(std::ceil(c.rate_hz * static_cast<double>(frame) * 10.0))) +
                       " baud");
    std::lock_guard lk(mu);
    require_state("IMU_CONFIG", {SimState::None, SimState::Ready, SimState::Ended});
    imu_cfg = c;
    return json{{"rate_hz", c.rate_hz}, {"format", to_string(c.format)}, {"baud", c.baud}, {"max_rate_hz", max_rate}, {"seed", c.seed}};
  }

  json cmd_gnss_config(const Args& a) {
    a.allow({"rate_hz", "grade", "sigma_h_m", "sigma_v_m", "sigma_vel_mps", "correlation_time_s", "lever_arm_b_m", "seed"});
    SimGnssConfig c;
    if (a.has("rate_hz")) {
      c.rate_hz = a.number_in("rate_hz", 1.0, 20.0, "Hz");
      const double ratio = cfg.truth_rate_hz / c.rate_hz;
      if (std::abs(ratio - std::round(ratio)) > 1e-9)
        throw BadRequest("GNSS_CONFIG: rate_hz " + fmt_num(c.rate_hz) + " must divide the " + fmt_num(cfg.truth_rate_hz) +
                         " Hz truth rate (1, 2, 4, 5, 8, 10 or 20 Hz at 200 Hz)");
    }
    if (a.has("grade")) {
      const std::string g = a.string("grade");
      const auto p = parse_sim_gnss_grade(g);
      if (!p) throw BadRequest("GNSS_CONFIG: grade '" + g + "' is not one of dgnss, rtk");
      c.grade = *p;
    }
    const auto sigma = [&](const char* k) {
      const double v = a.number(k);
      if (!(v > 0.0 && v <= 100.0)) throw BadRequest(std::string("GNSS_CONFIG: ") + k + " " + fmt_num(v) + " must be within (0, 100]");
      return v;
    };
    if (a.has("sigma_h_m")) c.sigma_h_m = sigma("sigma_h_m");
    if (a.has("sigma_v_m")) c.sigma_v_m = sigma("sigma_v_m");
    if (a.has("sigma_vel_mps")) c.sigma_vel_mps = sigma("sigma_vel_mps");
    if (a.has("correlation_time_s")) c.correlation_time_s = a.number_in("correlation_time_s", 0.0, 1e5, "s");
    if (a.has("lever_arm_b_m")) {
      c.lever_arm_b_m = a.vec3("lever_arm_b_m");
      if (c.lever_arm_b_m.norm() > 100.0) throw BadRequest("GNSS_CONFIG: lever_arm_b_m is longer than 100 m");
    }
    if (a.has("seed")) c.seed = a.unsigned_integer("seed");
    std::lock_guard lk(mu);
    require_state("GNSS_CONFIG", {SimState::None, SimState::Ready, SimState::Ended});
    gnss_cfg = c;
    const auto s = c.sigmas();
    return json{{"rate_hz", c.rate_hz}, {"grade", to_string(c.grade)}, {"sigma_h_m", s.h_m}, {"sigma_v_m", s.v_m}, {"sigma_vel_mps", s.vel_mps}};
  }

  json cmd_arm(const Args& a) {
    a.allow({});
    core::Scenario sc;
    SimImuConfig ic;
    SimGnssConfig gc;
    {
      std::lock_guard lk(mu);
      require_state("ARM", {SimState::Ready});
      sc = *scenario;
      ic = imu_cfg;
      gc = gnss_cfg;
    }
    set_state(SimState::Arming);
    std::unique_ptr<Run> r;
    try {
      r = std::make_unique<Run>(sc, cfg.truth_rate_hz, ic, gc);
    } catch (const std::exception& e) {
      set_state(SimState::Ready);
      throw BadRequest(std::string("ARM: ") + e.what());
    }
    r->start = sc.start;
    r->end = sc.start + static_cast<core::GpsTimeNs>(std::llround(core::scenario_duration_s(sc) * 1e9));
    r->gnss_period_ns = std::llround(1e9 / gc.rate_hz);
    r->delay_ns = std::llround(ic.sync_delay_s * 1e9);
    const core::GpsTimeNs first_pps = (sc.start + core::kNsPerSecond - 1) / core::kNsPerSecond * core::kNsPerSecond;
    r->next_pps = first_pps <= r->end ? first_pps : kNever;
    r->have_truth = r->epochs.next_truth(r->truth);
    advance_imu(*r);  // skips epoch 0, which ends no interval
    {
      std::lock_guard lk(mu);
      run = std::move(r);
      timed_signals.clear();
      next_timed_signal = std::numeric_limits<core::GpsTimeNs>::max();
      sky_changes.clear();
      sky_changes.emplace_back(std::numeric_limits<std::int64_t>::min(), sky);
    }
    set_state(SimState::Armed);
    return json::object();
  }

  json cmd_run(const Args& a) {
    a.allow({});
    {
      std::lock_guard lk(mu);
      require_state("RUN", {SimState::Armed});
      run->clock_origin = clock->now();
      end_early = false;
    }
    set_state(SimState::Running);
    cv.notify_all();
    return json{{"start_ns", run_start()}};
  }

  core::GpsTimeNs run_start() const {
    std::lock_guard lk(mu);
    return run ? run->start : sim_time;
  }

  json cmd_signal(const Args& a) {
    a.allow({"system", "satellite", "on", "at_ns"});
    if (!a.has("on")) throw BadRequest("SIGNAL: on (true or false) is missing");
    const bool on = a.boolean("on");
    if (a.has("system") == a.has("satellite")) throw BadRequest("SIGNAL: give exactly one of system (ALL, GPS, BDS, GLONASS, GALILEO) or satellite (e.g. G05)");
    TimedSignal t;
    t.on = on;
    if (a.has("system")) {
      t.system = a.string("system");
      if (t.system != "ALL" && system_index(t.system) < 0)
        throw BadRequest("SIGNAL: system '" + t.system + "' is not one of ALL, GPS, BDS, GLONASS, GALILEO");
    } else {
      const std::string sat = a.string("satellite");
      const auto p = parse_sat_id(sat);
      if (!p) throw BadRequest("SIGNAL: satellite '" + sat + "' is not a satellite id (G01…G32, C01…C63, R01…R24, E01…E36)");
      t.satellite = sat_id(p->first, p->second);
    }
    const auto plk = hold_producer();
    std::lock_guard lk(mu);
    if (a.has("at_ns")) {
      // Timed: at a scenario time of the armed or running scenario, not yet produced.
      t.at = a.integer("at_ns");
      if ((state != SimState::Armed && state != SimState::Running) || !run)
        throw BadRequest("SIGNAL at_ns needs state armed or running, simulator is " + std::string(to_string(state)));
      const core::GpsTimeNs done = state == SimState::Running ? sim_time : run->start;
      if (t.at <= done || t.at > run->end)
        throw BadRequest("SIGNAL: at_ns must be after the scenario time produced so far (" + std::to_string(done) +
                         ") and within the scenario (to " + std::to_string(run->end) + ")");
      const auto pos = std::upper_bound(timed_signals.begin(), timed_signals.end(), t.at,
                                        [](core::GpsTimeNs v, const TimedSignal& x) { return v < x.at; });
      timed_signals.insert(pos, t);
      next_timed_signal = timed_signals.front().at;
      return json{{"at_ns", t.at}, {"timed", static_cast<std::int64_t>(timed_signals.size())}};
    }
    apply_signal_locked(t);
    note_sky_change_locked();
    const int n = sky.satellites_used();
    return json{{"satellites", n}, {"pdop", std::isfinite(Sky::pdop(n)) ? json(Sky::pdop(n)) : json()}};
  }

  static int system_index(const std::string& sys) {
    for (int i = 0; i < 4; ++i)
      if (sys == kSystemNames[i]) return i;
    return -1;
  }

  /// Caller holds mu.
  void apply_signal_locked(const TimedSignal& t) {
    if (!t.system.empty()) {
      if (t.system == "ALL") {
        sky.system_on.fill(t.on);
        if (t.on) sky.satellites_off.clear();
      } else {
        sky.system_on[static_cast<std::size_t>(system_index(t.system))] = t.on;
      }
    } else if (t.on) {
      sky.satellites_off.erase(t.satellite);
    } else {
      sky.satellites_off.insert(t.satellite);
    }
  }

  /// The producer, about to produce an item at scenario time `t`: the timed
  /// signal changes due by then take effect at their own times.
  void apply_timed_signals(core::GpsTimeNs t) {
    if (t < next_timed_signal.load()) return;
    std::lock_guard lk(mu);
    while (!timed_signals.empty() && timed_signals.front().at <= t) {
      apply_signal_locked(timed_signals.front());
      sky_changes.emplace_back(timed_signals.front().at, sky);
      timed_signals.pop_front();
    }
    next_timed_signal = timed_signals.empty() ? std::numeric_limits<core::GpsTimeNs>::max() : timed_signals.front().at;
  }

  /// Caller holds mu. The change takes effect at the scenario time now: just
  /// after what has been produced.
  void note_sky_change_locked() {
    const core::GpsTimeNs t = (state == SimState::Running && run) ? std::min(sim_time + 1, run->end) : kNever;
    if (t == kNever) {
      sky_changes.clear();
      sky_changes.emplace_back(std::numeric_limits<std::int64_t>::min(), sky);
    } else {
      sky_changes.emplace_back(t, sky);
    }
  }

  // ── state changes ──

  /// Sets the state and broadcasts the state event (caller holds neither mu nor out_mu).
  void set_state(SimState s) {
    core::GpsTimeNs t;
    {
      std::lock_guard lk(mu);
      state = s;
      t = sim_time;
    }
    std::string line = "{\"event\":\"state\",\"state\":\"";
    line += to_string(s);
    line += "\",\"code\":";
    append_int(line, static_cast<int>(s));
    line += ",\"t_ns\":";
    append_int(line, t);
    line += "}\n";
    deliver(kState, std::move(line));
  }

  /// Holds the producer between two items (io thread). The producer updates
  /// sim_time only when its batch ends, so a change that takes effect "now"
  /// (a SIGNAL, POWER, STOP) must wait for that: otherwise items of the batch
  /// in progress, already past sim_time, would be produced under the old sky.
  std::unique_lock<std::mutex> hold_producer() {
    interrupt = true;
    out_cv.notify_all();
    std::unique_lock plk(produce_mu);
    interrupt = false;
    return plk;
  }

  /// STOP, EndEarly, the end of the scenario: an armed or running scenario ends.
  void stop_scenario(const std::string& why) {
    const auto plk = hold_producer();
    {
      std::lock_guard lk(mu);
      if (state != SimState::Running && state != SimState::Armed && state != SimState::Arming && state != SimState::Paused) return;
      run.reset();
      timed_signals.clear();
      next_timed_signal = std::numeric_limits<core::GpsTimeNs>::max();
      last_error = why == "stopped by STOP" ? std::string() : why;
    }
    set_state(SimState::Ended);
  }

  core::GpsTimeNs run_time_locked() const { return run->start + (clock->now() - run->clock_origin); }

  /// Scenario time now: while running, as far as the scenario has been
  /// produced (the clock's time, unless the clients hold the producer back).
  core::GpsTimeNs current_time() const {
    std::lock_guard lk(mu);
    return sim_time;
  }

  SimStatus status() const {
    std::lock_guard lk(mu);
    SimStatus s;
    s.state = state;
    s.sim_time = sim_time;
    if (scenario) {
      s.scenario_start = scenario->start;
      s.scenario_duration_s = core::scenario_duration_s(*scenario);
    }
    s.gps_on = sky.system_on[kGps];
    s.bds_on = sky.system_on[kBds];
    s.glonass_on = sky.system_on[kGlonass];
    s.galileo_on = sky.system_on[kGalileo];
    s.satellites_off = static_cast<int>(sky.satellites_off.size());
    s.power_offset_db = sky.power_offset_db;
    s.satellites = sky.satellites_used();
    s.pdop = Sky::pdop(s.satellites);
    return s;
  }

  // ── producer → io ──

  /// Queues a line for the control clients. The producer's lines go out when
  /// its batch ends (kick()); anyone else's at once.
  void deliver(Kind kind, std::string&& line) {
    std::unique_lock lk(out_mu);
    if (!serving) return;
    // Back-pressure: wait for the io thread rather than lose lines (io thread
    // callers never wait: their lines are few).
    const bool from_producer = std::this_thread::get_id() == producer.get_id();
    if (from_producer)
      out_cv.wait_for(lk, std::chrono::seconds(5),
                      [&] { return !serving || interrupt.load() || out_text.size() + out_imu.size() < kMaxOutboxBytes; });
    out_segs.push_back(Seg{kind, out_text.size(), line.size()});
    out_text.append(line);
    if (!from_producer) post_flush_locked();
  }
  /// The producer's batch is complete: hand it to the io thread.
  void kick() {
    std::lock_guard lk(out_mu);
    if (serving && (!out_text.empty() || !out_imu.empty())) post_flush_locked();
  }
  void deliver_imu(const std::string& bytes) {
    std::unique_lock lk(out_mu);
    if (!serving) return;
    out_cv.wait_for(lk, std::chrono::seconds(5),
                    [&] { return !serving || interrupt.load() || out_text.size() + out_imu.size() < kMaxOutboxBytes; });
    if (corrupt.load()) {
      std::uniform_int_distribution<int> len(0, 12), byte(0, 255);
      const int n = len(garbage_rng_imu);
      for (int i = 0; i < n; ++i) out_imu.push_back(static_cast<char>(byte(garbage_rng_imu)));
    }
    out_imu.append(bytes);
  }
  std::mt19937_64 garbage_rng_imu{0xBADC0DEu};  // under out_mu

  void post_flush_locked() {
    if (!flush_posted) {
      flush_posted = true;
      asio::post(net.io(), [this] { flush(); });
    }
  }

  void flush() {
    std::string text, imu;
    std::vector<Seg> segs;
    {
      std::lock_guard lk(out_mu);
      text.swap(out_text);
      imu.swap(out_imu);
      segs.swap(out_segs);
      flush_posted = false;
    }
    out_cv.notify_all();
    std::shared_ptr<const std::string> all, imu_buf;
    if (!text.empty()) all = std::make_shared<const std::string>(text);
    if (!imu.empty()) imu_buf = std::make_shared<const std::string>(std::move(imu));
    const auto targets = sessions;
    for (const auto& s : targets) {
      if (!s->control) {
        if (imu_buf) s->enqueue(imu_buf);
        continue;
      }
      if (!all) continue;
      if (s->sub_truth && s->sub_pps && s->sub_gnss) {
        s->enqueue(all);
        continue;
      }
      auto mine = std::make_shared<std::string>();
      for (const Seg& g : segs)
        if (g.kind == kState || (g.kind == kPps && s->sub_pps) || (g.kind == kTruth && s->sub_truth) ||
            (g.kind == kGnss && s->sub_gnss))
          mine->append(text, g.off, g.len);
      if (!mine->empty()) s->enqueue(std::move(mine));
    }
  }

  // ── the producer ──

  void advance_imu(Run& r) {
    for (;;) {
      if (!r.epochs.next_imu(r.imu_epoch)) {
        r.have_imu = false;
        return;
      }
      if (r.imu_epoch.interval_s > 0.0) break;
    }
    core::TruthEpoch e = r.imu_epoch;
    // Mounting: the sensor axes see the body's increments rotated by C_b_s.
    const Eigen::Vector3d dth = r.imu.C_b_s * e.dtheta_ib_b_rad;
    const Eigen::Vector3d dv = r.imu.C_b_s * e.dv_ib_b_mps;
    r.imu_inc = r.synth.sample(e.t + r.delay_ns, e.interval_s, dth, dv);
    r.have_imu = true;
  }

  std::string truth_line(const core::TruthEpoch& e) {
    std::string l;
    l.reserve(320);
    l += "{\"event\":\"truth\",\"t_ns\":";
    append_int(l, e.t);
    const auto field = [&](const char* k, double v) {
      l += ",\"";
      l += k;
      l += "\":";
      append_double(l, v);
    };
    field("lat_rad", e.lat_rad);
    field("lon_rad", e.lon_rad);
    field("height_m", e.height_m);
    field("ve_mps", e.v_enu_mps.x());
    field("vn_mps", e.v_enu_mps.y());
    field("vu_mps", e.v_enu_mps.z());
    field("heading_rad", e.heading_rad);
    field("pitch_rad", e.pitch_rad);
    field("roll_rad", e.roll_rad);
    l += "}\n";
    return l;
  }

  std::string gnss_line(const GnssObservation& o) {
    std::string l;
    l.reserve(360);
    l += "{\"event\":\"gnss\",\"t_ns\":";
    append_int(l, o.fix.t);
    const auto field = [&](const char* k, double v) {
      l += ",\"";
      l += k;
      l += "\":";
      append_double(l, v);
    };
    field("lat_rad", o.fix.lat_rad);
    field("lon_rad", o.fix.lon_rad);
    field("height_m", o.fix.height_m);
    field("ve_mps", o.fix.v_enu_mps.x());
    field("vn_mps", o.fix.v_enu_mps.y());
    field("vu_mps", o.fix.v_enu_mps.z());
    field("sigma_e_m", o.fix.sigma_enu_m.x());
    field("sigma_n_m", o.fix.sigma_enu_m.y());
    field("sigma_u_m", o.fix.sigma_enu_m.z());
    field("sigma_vel_mps", o.fix.sigma_v_enu_mps.x());
    l += ",\"solution\":\"";
    l += core::to_string(o.fix.solution);
    l += "\",\"satellites\":";
    append_int(l, o.satellites);
    field("pdop", o.pdop);
    l += "}\n";
    return l;
  }

  void emit_truth(Run& r) {
    const core::TruthEpoch& e = r.truth;
    if (truth_handler) truth_handler(core::to_nav_epoch(e));
    deliver(kTruth, truth_line(e));
    if ((e.t - r.start) % r.gnss_period_ns == 0) emit_gnss(r, e);
    std::lock_guard lk(mu);
    ++count.truth_epochs;
  }

  void emit_gnss(Run& r, const core::TruthEpoch& e) {
    Sky now;
    {
      std::lock_guard lk(mu);
      while (sky_changes.size() > 1 && sky_changes[1].first <= e.t) sky_changes.pop_front();
      now = sky_changes.empty() ? sky : sky_changes.front().second;
    }
    const int n = now.satellites_used();
    const auto sig = r.gnss.sigmas();
    const double scale = now.sigma_scale();
    const Eigen::Vector3d sigma_p(sig.h_m * scale, sig.h_m * scale, sig.v_m * scale);
    const double sigma_v = sig.vel_mps * scale;
    // The error processes run whether or not a fix comes out (the receiver's
    // errors do not wait for the signal).
    const double dt = static_cast<double>(r.gnss_period_ns) * 1e-9;
    const double phi = r.gnss.correlation_time_s > 0.0 ? std::exp(-dt / r.gnss.correlation_time_s) : 0.0;
    Eigen::Vector3d w(r.gnss_noise(), r.gnss_noise(), r.gnss_noise());
    const Eigen::Vector3d wv(r.gnss_noise(), r.gnss_noise(), r.gnss_noise());
    // Unit-variance Gauss–Markov state, scaled by the σ in effect.
    if (!r.gm_started) {
      r.gm_error = w;
      r.gm_started = true;
    } else {
      r.gm_error = phi * r.gm_error + std::sqrt(1.0 - phi * phi) * w;
    }
    if (n < 4) return;  // no fix: the outage
    const Eigen::Matrix3d C_b_n = core::C_b_n_from_euler(core::EulerAngles{e.heading_rad, e.pitch_rad, e.roll_rad});
    const Eigen::Vector3d l_n = C_b_n * r.gnss.lever_arm_b_m;
    // Antenna velocity: v + C_b_n (ω_nb_b × l_b), ω_nb_b = ω_ib_b − C_n_b (ω_ie + ω_en).
    const Eigen::Vector3d omega_in = core::earth_rate_enu_radps(e.lat_rad) + core::omega_en_n_radps(e.lat_rad, e.height_m, e.v_enu_mps);
    const Eigen::Vector3d omega_nb_b = e.omega_ib_b_radps - C_b_n.transpose() * omega_in;
    const Eigen::Vector3d v_ant = e.v_enu_mps + C_b_n * omega_nb_b.cross(r.gnss.lever_arm_b_m);
    const Eigen::Vector3d d_enu = l_n + sigma_p.cwiseProduct(r.gm_error);
    const auto radii = core::radii_of_curvature(e.lat_rad);
    GnssObservation obs;
    obs.fix.t = e.t;
    obs.fix.lat_rad = e.lat_rad + d_enu.y() / (radii.meridian_m + e.height_m);
    obs.fix.lon_rad = e.lon_rad + d_enu.x() / ((radii.prime_vertical_m + e.height_m) * std::cos(e.lat_rad));
    obs.fix.height_m = e.height_m + d_enu.z();
    obs.fix.sigma_enu_m = sigma_p;
    obs.fix.has_velocity = true;
    obs.fix.v_enu_mps = v_ant + sigma_v * wv;
    obs.fix.sigma_v_enu_mps = Eigen::Vector3d::Constant(sigma_v);
    obs.fix.solution = r.gnss.grade == SimGnssGrade::Rtk ? core::NavSolution::RtkFixed : core::NavSolution::Dgnss;
    obs.satellites = n;
    obs.pdop = Sky::pdop(n);
    if (feed.gnss) feed.gnss(obs);
    deliver(kGnss, gnss_line(obs));
    std::lock_guard lk(mu);
    ++count.gnss_fixes;
  }

  void emit_imu(Run& r) {
    if (feed.imu) feed.imu(r.imu_inc);
    std::string bytes;
    if (r.imu.format == SimImuFormat::Binary) bytes = formats::encode_gsim_imu_frame(r.imu_inc, r.imu_sequence++);
    else bytes = formats::format_gtimu(core::to_imu_sample(r.imu_inc));
    // The serial line: a frame starts when the line is free and it is due, and
    // is released when its last byte has left.
    const core::GpsTimeNs begin = std::max(r.line_free, r.imu_inc.t);
    const core::GpsTimeNs done = begin + static_cast<core::GpsTimeNs>(std::llround(static_cast<double>(bytes.size()) * 10.0 * 1e9 / r.imu.baud));
    r.line_free = done;
    r.serial.emplace_back(done, std::move(bytes));
    {
      std::lock_guard lk(mu);
      ++count.imu_samples;
    }
    advance_imu(r);
  }

  void emit_pps(Run& r) {
    const auto wt = core::week_tow_from_gps_time(r.next_pps);
    std::string l = "{\"event\":\"pps\",\"t_ns\":";
    append_int(l, r.next_pps);
    l += ",\"gps_week\":";
    append_int(l, wt.week);
    l += ",\"gps_tow_s\":";
    append_double(l, wt.tow_s);
    l += "}\n";
    deliver(kPps, std::move(l));
    r.next_pps += core::kNsPerSecond;
    if (r.next_pps > r.end) r.next_pps = kNever;
    std::lock_guard lk(mu);
    ++count.pps;
  }

  void release_serial(Run& r, core::GpsTimeNs upto) {
    std::string bytes;
    while (!r.serial.empty() && r.serial.front().first <= upto) {
      bytes += r.serial.front().second;
      r.serial.pop_front();
    }
    if (!bytes.empty() && cfg.imu_port >= 0) deliver_imu(bytes);
  }

  /// Produces every item due by scenario time T, up to a batch's worth. Returns
  /// true when the scenario is exhausted. Caller holds produce_mu.
  bool produce(Run& r, core::GpsTimeNs T) {
    for (std::size_t items = 0; items < kMaxItemsPerBatch && !interrupt.load(); ++items) {
      const core::GpsTimeNs tt = r.have_truth ? r.truth.t : kNever;
      const core::GpsTimeNs ti = r.have_imu ? r.imu_inc.t : kNever;
      const core::GpsTimeNs tp = r.next_pps;
      const core::GpsTimeNs tmin = std::min({tt, ti, tp});
      if (tmin == kNever) {
        release_serial(r, kNever);
        return true;
      }
      if (tmin > T) {
        r.produced = T;
        break;
      }
      apply_timed_signals(tmin);
      r.produced = tmin;
      if (tt == tmin) {
        emit_truth(r);
        r.have_truth = r.epochs.next_truth(r.truth);
      } else if (ti == tmin) {
        emit_imu(r);
      } else {
        emit_pps(r);
      }
    }
    release_serial(r, T);
    return false;
  }

  void producer_loop() {
    std::unique_lock lk(mu);
    for (;;) {
      cv.wait(lk, [&] { return quit || (state == SimState::Running && run); });
      if (quit) return;
      lk.unlock();
      bool finished = false;
      std::string failure;
      for (;;) {
        core::GpsTimeNs T = 0, next_due = kNever;
        {
          std::lock_guard plk(produce_mu);
          Run* r = nullptr;
          {
            std::lock_guard slk(mu);
            if (quit || state != SimState::Running || !run) break;
            r = run.get();
            T = run_time_locked();
          }
          if (end_early.exchange(false)) {
            failure = "ended early (fault injection)";
            finished = true;
          } else {
            try {
              finished = produce(*r, T);
            } catch (const std::exception& e) {
              failure = std::string("scenario failed: ") + e.what();
              finished = true;
            }
            next_due = std::min({r->have_truth ? r->truth.t : kNever, r->have_imu ? r->imu_inc.t : kNever, r->next_pps});
          }
          if (!finished) {
            std::lock_guard slk(mu);
            sim_time = std::clamp(r->produced, r->start, r->end);
          }
        }
        if (finished) {
          {
            std::lock_guard plk(produce_mu);
            std::lock_guard slk(mu);
            if (run && failure.empty()) sim_time = run->end;
            run.reset();
            last_error = failure;
          }
          set_state(SimState::Ended);
          kick();
          break;
        }
        kick();
        wait_for_readers();
        // Sleep until the next item is due, but at least a quantum of real time
        // (1 ms): items go out in batches, so that a fast clock costs one
        // hand-over to the io thread per batch rather than one per item.
        double wait_s = 0.0;
        if (next_due != kNever && next_due > T)
          wait_s = std::max(kBatchQuantum_s, std::min(0.002, static_cast<double>(next_due - T) * 1e-9 / clock->speed()));
        if (interrupt.load()) {
          std::this_thread::yield();  // a state change is waiting for produce_mu
        } else if (wait_s > 0.0) {
          std::unique_lock wl(mu);
          cv.wait_for(wl, std::chrono::duration<double>(wait_s), [&] { return quit || end_early.load(); });
        }
      }
      lk.lock();
    }
  }

  /// What waits to be sent: the outbox, the sessions' queues and the terminal's.
  std::size_t backlog_bytes() {
    std::size_t n = queued_total.load();
    {
      std::lock_guard lk(out_mu);
      n += out_text.size() + out_imu.size();
    }
    if (feed.backlog_bytes) n += feed.backlog_bytes();
    return n;
  }
  void wait_for_readers() {
    const auto since = std::chrono::steady_clock::now();
    while (!interrupt.load() && backlog_bytes() > kBackpressureBytes &&
           std::chrono::steady_clock::now() - since < kBackpressureWait) {
      std::unique_lock wl(mu);
      if (cv.wait_for(wl, std::chrono::milliseconds(1), [&] { return quit || end_early.load(); })) return;
    }
  }

  // ── lifecycle ──

  void accept(tcp::acceptor& acc, bool control) {
    detail::accept_clients(acc, [this, control](tcp::socket s) {
      auto session = std::make_shared<Session>(*this, std::move(s), control);
      sessions.insert(session);
      session->start();
    });
  }

  void start() {
    if (net.running()) throw std::runtime_error("GSIM emulator: already started");
    net.prepare();
    bound_port = detail::listen_on(acceptor, cfg.host, cfg.port, "GSIM emulator", "GSIM/1 control port");
    if (cfg.imu_port >= 0) {
      try {
        bound_imu_port = detail::listen_on(imu_acceptor, cfg.host, cfg.imu_port, "GSIM emulator", "IMU output port");
      } catch (...) {
        boost::system::error_code ignored;
        acceptor.close(ignored);
        throw;
      }
    }
    {
      std::lock_guard lk(out_mu);
      serving = true;
    }
    {
      std::lock_guard lk(mu);
      quit = false;
    }
    // The producer first: the io thread compares thread ids with it.
    producer = std::thread([this] { producer_loop(); });
    accept(acceptor, true);
    if (cfg.imu_port >= 0) accept(imu_acceptor, false);
    net.start();
  }

  void stop() noexcept {
    {
      std::lock_guard lk(mu);
      quit = true;
    }
    cv.notify_all();
    {
      std::lock_guard lk(out_mu);
      serving = false;
    }
    out_cv.notify_all();
    if (producer.joinable()) producer.join();
    if (!net.running()) return;
    net.stop([this] {
      boost::system::error_code ignored;
      acceptor.close(ignored);
      imu_acceptor.close(ignored);
      const auto all = sessions;
      for (const auto& s : all) s->begin_close();
    });
    sessions.clear();
    boost::system::error_code ignored;
    acceptor.close(ignored);
    imu_acceptor.close(ignored);
  }

  void drop_all() {
    asio::post(net.io(), [this] {
      const auto all = sessions;
      for (const auto& s : all) s->drop();
    });
  }
};

GsimEmulator::GsimEmulator(GsimEmulatorConfig cfg, std::shared_ptr<const VirtualClock> clock)
    : impl_(std::make_unique<Impl>(std::move(cfg), std::move(clock))) {}
GsimEmulator::~GsimEmulator() { stop(); }

void GsimEmulator::set_feed(SimulatorFeed feed) { impl_->feed = std::move(feed); }
void GsimEmulator::on_truth(std::function<void(const core::NavEpoch&)> handler) { impl_->truth_handler = std::move(handler); }
void GsimEmulator::start() { impl_->start(); }
void GsimEmulator::stop() noexcept { impl_->stop(); }
int GsimEmulator::port() const {
  const int p = impl_->bound_port.load();
  return p != 0 ? p : impl_->cfg.port;
}
int GsimEmulator::imu_port() const {
  const int p = impl_->bound_imu_port.load();
  return p != 0 ? p : impl_->cfg.imu_port;
}
std::string GsimEmulator::endpoint() const { return impl_->cfg.host + ":" + std::to_string(port()); }
std::string GsimEmulator::imu_endpoint() const { return impl_->cfg.host + ":" + std::to_string(imu_port()); }

void GsimEmulator::inject(SimFault f) {
  switch (f) {
    case SimFault::DropConnections:
      if (impl_->net.running()) impl_->drop_all();
      break;
    case SimFault::StallReplies: impl_->stall = true; break;
    case SimFault::CorruptFrames: impl_->corrupt = true; break;
    case SimFault::EndEarly:
      impl_->end_early = true;
      impl_->cv.notify_all();
      break;
  }
}
void GsimEmulator::clear(SimFault f) {
  switch (f) {
    case SimFault::DropConnections: break;
    case SimFault::StallReplies: impl_->stall = false; break;
    case SimFault::CorruptFrames: impl_->corrupt = false; break;
    case SimFault::EndEarly: impl_->end_early = false; break;
  }
}

SimStatus GsimEmulator::status() const { return impl_->status(); }
SimImuConfig GsimEmulator::imu_config() const {
  std::lock_guard lk(impl_->mu);
  return impl_->imu_cfg;
}
SimGnssConfig GsimEmulator::gnss_config() const {
  std::lock_guard lk(impl_->mu);
  return impl_->gnss_cfg;
}
GsimEmulatorCounters GsimEmulator::counters() const {
  std::lock_guard lk(impl_->mu);
  return impl_->count;
}

}  // namespace navcal::drivers::emulators
