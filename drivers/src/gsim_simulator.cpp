#include "navcal/drivers/gsim_simulator.hpp"
#include "navcal/drivers/formats/flat_json.hpp"
#include "navcal/drivers/formats/json_text.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"

namespace navcal::drivers {

using nlohmann::json;

// ───────────────────────────── enums of nav_simulator.hpp ─────────────────────────────

std::string_view to_string(SimState s) {
  switch (s) {
    case SimState::None: return "none";
    case SimState::Loading: return "loading";
    case SimState::Ready: return "ready";
    case SimState::Arming: return "arming";
    case SimState::Armed: return "armed";
    case SimState::Running: return "running";
    case SimState::Paused: return "paused";
    case SimState::Ended: return "ended";
  }
  return "unknown";
}

std::optional<SimState> parse_sim_state(std::string_view s) {
  for (int i = 0; i <= 7; ++i)
    if (to_string(static_cast<SimState>(i)) == s) return static_cast<SimState>(i);
  return std::nullopt;
}

std::string_view to_string(SimImuFormat f) { return f == SimImuFormat::Binary ? "binary" : "gtimu"; }
std::optional<SimImuFormat> parse_sim_imu_format(std::string_view s) {
  if (s == "gtimu") return SimImuFormat::Gtimu;
  if (s == "binary") return SimImuFormat::Binary;
  return std::nullopt;
}

std::string_view to_string(SimGnssGrade g) { return g == SimGnssGrade::Rtk ? "rtk" : "dgnss"; }
std::optional<SimGnssGrade> parse_sim_gnss_grade(std::string_view s) {
  if (s == "dgnss") return SimGnssGrade::Dgnss;
  if (s == "rtk") return SimGnssGrade::Rtk;
  return std::nullopt;
}

// ───────────────────────────── the driver ─────────────────────────────

namespace {

std::string seconds_text(std::chrono::milliseconds d) {
  const double s = static_cast<double>(d.count()) / 1000.0;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", s);
  return buf;
}

/// An event line's fields, from the tree of the full reader.
struct TreeFields {
  const json& j;
  double number(const char* k) const {
    const auto it = j.find(k);
    return it != j.end() && it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
  }
  std::optional<std::int64_t> integer(const char* k) const {
    const auto it = j.find(k);
    if (it == j.end() || !it->is_number_integer()) return std::nullopt;
    return it->get<std::int64_t>();
  }
  std::optional<std::string_view> string(const char* k) const {
    const auto it = j.find(k);
    if (it == j.end() || !it->is_string()) return std::nullopt;
    return std::string_view(it->get_ref<const std::string&>());
  }
};

/// The same fields from the one-level reader (the truth and gnss lines: the
/// hot path, read without a tree).
struct FlatFields {
  const formats::FlatJsonObject& o;
  double number(const char* k) const {
    const auto* v = o.find(k);
    return v && v->is_number() ? v->as_double() : std::numeric_limits<double>::quiet_NaN();
  }
  std::optional<std::int64_t> integer(const char* k) const {
    const auto* v = o.find(k);
    if (!v || v->type != formats::FlatJsonValue::Type::Integer) return std::nullopt;
    return v->integer;
  }
  std::optional<std::string_view> string(const char* k) const {
    const auto* v = o.find(k);
    if (!v || v->type != formats::FlatJsonValue::Type::String) return std::nullopt;
    return v->string;
  }
};

}  // namespace

struct GsimSimulator::Impl {
  explicit Impl(GsimSimulatorConfig c) : cfg(std::move(c)), device("simulator " + cfg.host + ":" + std::to_string(cfg.port)) {}
  ~Impl() { close(); }

  const GsimSimulatorConfig cfg;
  const std::string device;

  std::mutex write_mu;  ///< one request line at a time on the socket
  int fd = -1;
  std::thread reader;

  mutable std::mutex mu;
  std::condition_variable cv;  ///< replies, events, truth, link loss
  struct Pending {
    bool done = false;
    json reply;
  };
  std::map<std::int64_t, Pending> pending;
  std::int64_t next_id = 1;
  bool connected = false, lost = false;
  std::string lost_reason;
  std::deque<core::NavEpoch> truth;
  std::deque<core::NavEpoch> gnss;
  std::deque<SimEvent> events;
  SimCounters count;
  bool truth_subscribed = false;

  [[noreturn]] void fail(const std::string& what) const { throw DeviceError(device, what); }

  void connect() {
    {
      std::lock_guard lk(mu);
      if (connected) return;
    }
    join_reader();
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    const int gai = ::getaddrinfo(cfg.host.c_str(), std::to_string(cfg.port).c_str(), &hints, &res);
    if (gai != 0) fail(std::string("cannot resolve host (") + ::gai_strerror(gai) + ")");
    int s = -1;
    std::string why = "no address";
    for (addrinfo* a = res; a && s < 0; a = a->ai_next) {
      s = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
      if (s < 0) {
        why = std::strerror(errno);
        continue;
      }
      const int flags = ::fcntl(s, F_GETFL, 0);
      ::fcntl(s, F_SETFL, flags | O_NONBLOCK);
      int rc = ::connect(s, a->ai_addr, a->ai_addrlen);
      if (rc < 0 && errno == EINPROGRESS) {
        pollfd p{s, POLLOUT, 0};
        rc = ::poll(&p, 1, static_cast<int>(cfg.connect_timeout.count()));
        if (rc == 0) {
          why = "connection timed out after " + seconds_text(cfg.connect_timeout) + " s";
          rc = -1;
        } else if (rc > 0) {
          int err = 0;
          socklen_t len = sizeof err;
          ::getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len);
          if (err != 0) {
            why = std::strerror(err);
            rc = -1;
          } else {
            rc = 0;
          }
        } else {
          why = std::strerror(errno);
        }
      } else if (rc < 0) {
        why = std::strerror(errno);
      }
      if (rc != 0) {
        ::close(s);
        s = -1;
        continue;
      }
      ::fcntl(s, F_SETFL, flags);
      int one = 1;
      ::setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    }
    ::freeaddrinfo(res);
    if (s < 0) fail("cannot connect (" + why + ")");
    {
      std::lock_guard lk(mu);
      fd = s;
      connected = true;
      lost = false;
      lost_reason.clear();
      pending.clear();
      truth.clear();
      gnss.clear();
      events.clear();
    }
    reader = std::thread([this, s] { read_loop(s); });
    if (cfg.subscribe_truth || cfg.subscribe_pps || cfg.subscribe_gnss) {
      request("SUBSCRIBE", json{{"truth", cfg.subscribe_truth}, {"pps", cfg.subscribe_pps}, {"gnss", cfg.subscribe_gnss}});
      std::lock_guard lk(mu);
      truth_subscribed = cfg.subscribe_truth;
    }
  }

  void join_reader() {
    if (reader.joinable()) reader.join();
    std::lock_guard lk(mu);
    if (fd >= 0 && !connected) {
      ::close(fd);
      fd = -1;
    }
  }

  void close() noexcept {
    int s;
    {
      std::lock_guard lk(mu);
      s = fd;
      if (connected) {
        connected = false;
        lost = true;
        lost_reason = "closed by the station";
      }
    }
    cv.notify_all();
    if (s >= 0) ::shutdown(s, SHUT_RDWR);  // wakes the reader
    if (reader.joinable()) reader.join();
    std::lock_guard lk(mu);
    if (fd >= 0) {
      ::close(fd);
      fd = -1;
    }
  }

  void mark_lost(const std::string& why) {
    {
      std::lock_guard lk(mu);
      if (!lost) {
        lost = true;
        lost_reason = why;
      }
      connected = false;
    }
    cv.notify_all();
  }

  void read_loop(int s) {
    std::string buf;
    char rx[65536];
    for (;;) {
      const ssize_t n = ::recv(s, rx, sizeof rx, 0);
      if (n == 0) {
        mark_lost("connection closed by the simulator");
        return;
      }
      if (n < 0) {
        if (errno == EINTR) continue;
        mark_lost(std::string("connection lost (") + std::strerror(errno) + ")");
        return;
      }
      buf.append(rx, static_cast<std::size_t>(n));
      Batch batch;
      std::size_t start = 0;
      for (;;) {
        const std::size_t nl = buf.find('\n', start);
        if (nl == std::string::npos) break;
        std::string_view line(buf.data() + start, nl - start);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        if (!line.empty()) on_line(line, batch);
        start = nl + 1;
      }
      buf.erase(0, start);
      if (buf.size() > (4u << 20)) {  // a "line" of megabytes is not GSIM/1
        ++batch.garbage;
        buf.clear();
      }
      apply(batch);
    }
  }

  /// What one read brought, applied under one lock with one wake-up.
  struct Batch {
    std::vector<core::NavEpoch> truth;
    std::vector<core::NavEpoch> gnss;
    std::vector<SimEvent> events;
    std::vector<std::pair<std::int64_t, json>> replies;
    std::uint64_t garbage = 0, stray = 0;
  };

  void apply(Batch& b) {
    if (b.truth.empty() && b.gnss.empty() && b.events.empty() && b.replies.empty() && b.garbage == 0 && b.stray == 0) return;
    {
      std::lock_guard lk(mu);
      count.garbage_lines += b.garbage;
      count.stray_replies += b.stray;
      count.truth_received += b.truth.size();
      count.events_received += b.events.size();
      for (auto& e : b.truth) {
        if (truth.size() >= cfg.truth_queue_capacity) ++count.truth_dropped;
        else truth.push_back(e);
      }
      count.gnss_received += b.gnss.size();
      for (auto& e : b.gnss) {
        if (gnss.size() >= cfg.gnss_queue_capacity) ++count.gnss_dropped;
        else gnss.push_back(e);
      }
      for (auto& e : b.events) {
        if (events.size() >= cfg.event_queue_capacity) ++count.events_dropped;
        else events.push_back(e);
      }
      for (auto& [id, j] : b.replies) {
        const auto it = pending.find(id);
        if (it == pending.end()) {
          ++count.stray_replies;
          continue;
        }
        it->second.done = true;
        it->second.reply = std::move(j);
      }
    }
    cv.notify_all();
  }

  void on_line(std::string_view line, Batch& b) {
    // The truth and gnss events, thousands a second, are one-level objects:
    // read without a tree. Anything else, or a line the one-level reader
    // declines, goes to the full reader.
    if (const auto flat = formats::read_flat_json_object(line)) {
      const FlatFields f{*flat};
      if (const auto ev = f.string("event"); ev && (*ev == "truth" || *ev == "gnss")) {
        on_fix_event(*ev, f, b);
        return;
      }
    }
    // A simulator's line is a few levels deep; a deeper or broken one is garbage.
    auto parsed = formats::try_parse_json_text(line, {.max_depth = 16, .max_bytes = line.size()});
    if (!parsed || !parsed->is_object()) {
      ++b.garbage;
      return;
    }
    json j = std::move(*parsed);
    if (const auto ev = j.find("event"); ev != j.end() && ev->is_string()) {
      on_event(ev->get_ref<const std::string&>(), j, b);
      return;
    }
    const auto id = j.find("id");
    const auto ok = j.find("ok");
    if (ok == j.end() || !ok->is_boolean() || id == j.end()) {
      ++b.garbage;
      return;
    }
    if (!id->is_number_integer()) {
      // Our ids are integers: a reply with id null answers a line the simulator
      // could not read, which is no pending request of ours.
      ++b.stray;
      return;
    }
    const std::int64_t key = id->get<std::int64_t>();
    b.replies.emplace_back(key, std::move(j));
  }

  /// A truth or gnss event; `Fields` reads the line's members (TreeFields or FlatFields).
  template <class Fields>
  static void on_fix_event(std::string_view kind, const Fields& f, Batch& b) {
    const auto t = f.integer("t_ns");
    if (!t) {
      ++b.garbage;
      return;
    }
    // truth and gnss events share the time tag, position and velocity fields.
    core::NavEpoch e;
    e.t = *t;
    e.lat_rad = f.number("lat_rad");
    e.lon_rad = f.number("lon_rad");
    e.height_m = f.number("height_m");
    e.v_enu_mps = Eigen::Vector3d(f.number("ve_mps"), f.number("vn_mps"), f.number("vu_mps"));
    if (kind == "truth") {
      e.heading_rad = f.number("heading_rad");
      e.pitch_rad = f.number("pitch_rad");
      e.roll_rad = f.number("roll_rad");
      b.truth.push_back(e);
      return;
    }
    // A fix the simulator's receiver handed the terminal: position and
    // velocity, its solution type, satellites and PDOP (no attitude).
    e.pdop = f.number("pdop");
    if (const auto sats = f.integer("satellites")) e.satellites = static_cast<int>(std::clamp<std::int64_t>(*sats, -1, 1000));
    if (const auto sol = f.string("solution"))
      e.solution = core::parse_nav_solution(*sol).value_or(core::NavSolution::Unknown);
    b.gnss.push_back(e);
  }

  void on_event(const std::string& kind, const json& j, Batch& b) {
    if (kind == "truth" || kind == "gnss") {
      on_fix_event(kind, TreeFields{j}, b);
      return;
    }
    const auto t_it = j.find("t_ns");
    const bool has_t = t_it != j.end() && t_it->is_number_integer();
    SimEvent ev;
    if (kind == "state") {
      const auto st = j.find("state");
      std::optional<SimState> s;
      if (st != j.end() && st->is_string()) s = parse_sim_state(st->get_ref<const std::string&>());
      if (!s) {
        ++b.garbage;
        return;
      }
      ev.kind = SimEvent::Kind::State;
      ev.state = *s;
    } else if (kind == "pps" && has_t) {
      ev.kind = SimEvent::Kind::Pps;
    } else {
      ++b.garbage;
      return;
    }
    ev.t = has_t ? t_it->get<core::GpsTimeNs>() : 0;
    b.events.push_back(ev);
  }

  /// Sends one request and waits for its reply; returns "data".
  json request(const std::string& cmd, json args = json::object()) {
    std::int64_t id;
    int s;
    {
      std::lock_guard lk(mu);
      if (!connected) {
        if (lost) fail(cmd + " not sent: " + lost_reason);
        fail(cmd + " not sent: not connected");
      }
      id = next_id++;
      pending[id];
      s = fd;
      ++count.requests;
    }
    args["id"] = id;
    args["cmd"] = cmd;
    const std::string line = args.dump() + "\n";
    {
      std::lock_guard wl(write_mu);
      std::size_t off = 0;
      while (off < line.size()) {
        const ssize_t n = ::send(s, line.data() + off, line.size() - off, MSG_NOSIGNAL);
        if (n < 0) {
          if (errno == EINTR) continue;
          const std::string why = std::string("connection lost (") + std::strerror(errno) + ")";
          {
            std::lock_guard lk(mu);
            pending.erase(id);
          }
          mark_lost(why);
          fail(cmd + " not sent: " + why);
        }
        off += static_cast<std::size_t>(n);
      }
    }
    std::unique_lock lk(mu);
    const bool answered = cv.wait_for(lk, cfg.request_timeout, [&] { return pending[id].done || lost; });
    if (!answered || !pending[id].done) {
      pending.erase(id);
      if (lost) fail("no reply to " + cmd + ": " + lost_reason);
      fail("no reply to " + cmd + " within " + seconds_text(cfg.request_timeout) + " s");
    }
    json reply = std::move(pending[id].reply);
    pending.erase(id);
    lk.unlock();
    if (!reply["ok"].get<bool>()) {
      const std::string err = reply.contains("error") && reply["error"].is_string() ? reply["error"].get<std::string>() : reply.dump();
      fail(cmd + " refused: " + err);
    }
    return reply.contains("data") ? reply["data"] : json::object();
  }

  template <class T>
  std::optional<T> next(std::deque<T>& q, std::chrono::milliseconds timeout) {
    std::unique_lock lk(mu);
    cv.wait_for(lk, timeout, [&] { return !q.empty() || lost; });
    if (!q.empty()) {
      T v = q.front();
      q.pop_front();
      return v;
    }
    if (lost) fail("link lost: " + lost_reason);
    return std::nullopt;
  }
};

GsimSimulator::GsimSimulator(GsimSimulatorConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {
  if (impl_->cfg.port <= 0 || impl_->cfg.port > 65535) throw std::invalid_argument(impl_->device + ": port must be within 1…65535");
  if (impl_->cfg.request_timeout.count() <= 0) throw std::invalid_argument(impl_->device + ": request timeout must be > 0");
}
GsimSimulator::~GsimSimulator() = default;

std::string GsimSimulator::name() const { return impl_->device; }
void GsimSimulator::connect() { impl_->connect(); }
void GsimSimulator::close() noexcept { impl_->close(); }

std::string GsimSimulator::identify() {
  const json d = impl_->request("IDN");
  return d.value("idn", std::string());
}

SimStatus GsimSimulator::status() {
  const json d = impl_->request("STATUS");
  SimStatus s;
  try {
    const auto st = parse_sim_state(d.at("state").get<std::string>());
    if (!st) impl_->fail("STATUS: unknown state " + d.at("state").dump());
    s.state = *st;
    s.sim_time = d.at("t_ns").get<core::GpsTimeNs>();
    s.scenario_start = d.at("start_ns").get<core::GpsTimeNs>();
    s.scenario_duration_s = d.at("duration_s").get<double>();
    const json& sys = d.at("systems");
    s.gps_on = sys.at("GPS").get<bool>();
    s.bds_on = sys.at("BDS").get<bool>();
    s.glonass_on = sys.at("GLONASS").get<bool>();
    s.galileo_on = sys.at("GALILEO").get<bool>();
    s.satellites_off = d.at("satellites_off").get<int>();
    s.power_offset_db = d.at("power_offset_db").get<double>();
    s.satellites = d.at("satellites").get<int>();
    s.pdop = TreeFields{d}.number("pdop");
  } catch (const json::exception& e) {
    impl_->fail(std::string("STATUS reply not understood (") + e.what() + ")");
  }
  std::lock_guard lk(impl_->mu);
  s.truth_subscribed = impl_->truth_subscribed;
  return s;
}

void GsimSimulator::load(const std::string& scenario_json_text, std::optional<core::GpsTimeNs> start) {
  auto sc = formats::try_parse_json_text(scenario_json_text);
  if (!sc || !sc->is_object()) impl_->fail("LOAD not sent: the scenario is not a JSON object (S.json)");
  json args{{"scenario", std::move(*sc)}};
  if (start) args["start_ns"] = *start;
  impl_->request("LOAD", std::move(args));
}

void GsimSimulator::configure_imu(const SimImuConfig& c) {
  json mounting = json::array();
  for (int r = 0; r < 3; ++r) mounting.push_back(json::array({c.C_b_s(r, 0), c.C_b_s(r, 1), c.C_b_s(r, 2)}));
  impl_->request("IMU_CONFIG", json{{"rate_hz", c.rate_hz},
                                    {"format", to_string(c.format)},
                                    {"baud", c.baud},
                                    {"error_model", json::parse(formats::imu_error_model_to_json(c.model))},
                                    {"seed", c.seed},
                                    {"mounting", std::move(mounting)},
                                    {"sync_delay_us", c.sync_delay_s * 1e6}});
}

void GsimSimulator::configure_gnss(const SimGnssConfig& c) {
  const auto s = c.sigmas();
  impl_->request("GNSS_CONFIG", json{{"rate_hz", c.rate_hz},
                                     {"grade", to_string(c.grade)},
                                     {"sigma_h_m", s.h_m},
                                     {"sigma_v_m", s.v_m},
                                     {"sigma_vel_mps", s.vel_mps},
                                     {"correlation_time_s", c.correlation_time_s},
                                     {"lever_arm_b_m", json::array({c.lever_arm_b_m[0], c.lever_arm_b_m[1], c.lever_arm_b_m[2]})},
                                     {"seed", c.seed}});
}

void GsimSimulator::arm() { impl_->request("ARM"); }
void GsimSimulator::run() { impl_->request("RUN"); }

void GsimSimulator::stop() noexcept {
  // Both, whatever the first one did: the scenario stopped and the RF off.
  try {
    impl_->request("STOP");
  } catch (...) {
  }
  try {
    impl_->request("SIGNAL", json{{"system", "ALL"}, {"on", false}});
  } catch (...) {
  }
}

void GsimSimulator::set_signal(const std::string& target, bool on, std::optional<core::GpsTimeNs> at) {
  json args{{"on", on}};
  if (at) args["at_ns"] = *at;
  if (target == "ALL" || target == "GPS" || target == "BDS" || target == "GLONASS" || target == "GALILEO") args["system"] = target;
  else args["satellite"] = target;
  impl_->request("SIGNAL", std::move(args));
}

void GsimSimulator::set_power(double offset_db) {
  if (!std::isfinite(offset_db)) impl_->fail("POWER not sent: the offset must be a finite number of dB");
  impl_->request("POWER", json{{"offset_db", offset_db}});
}

core::GpsTimeNs GsimSimulator::time() {
  const json d = impl_->request("GET_TIME");
  if (!d.contains("t_ns") || !d["t_ns"].is_number_integer()) impl_->fail("GET_TIME reply has no t_ns");
  return d["t_ns"].get<core::GpsTimeNs>();
}

std::optional<core::NavEpoch> GsimSimulator::next_truth(std::chrono::milliseconds timeout) { return impl_->next(impl_->truth, timeout); }
std::optional<core::NavEpoch> GsimSimulator::next_gnss(std::chrono::milliseconds timeout) { return impl_->next(impl_->gnss, timeout); }
std::optional<SimEvent> GsimSimulator::next_event(std::chrono::milliseconds timeout) { return impl_->next(impl_->events, timeout); }

SimCounters GsimSimulator::counters() const {
  std::lock_guard lk(impl_->mu);
  return impl_->count;
}

}  // namespace navcal::drivers
