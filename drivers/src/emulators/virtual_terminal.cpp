#include "navcal/drivers/emulators/virtual_terminal.hpp"

#include <Eigen/Dense>
#include <array>
#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "navcal/core/earth.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/nmea.hpp"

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

VirtualTerminalConfig virtual_terminal_config_from_json(const std::string& json_text, VirtualTerminalConfig base) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::exception& e) {
    // parse_error for bad syntax, out_of_range for a number beyond a double (1e999).
    throw std::invalid_argument(std::string("virtual terminal config: not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object()) throw std::invalid_argument("virtual terminal config: the document must be a JSON object");
  object_with_keys(j, "", {"seed", "gyro", "accel", "output_rate_hz", "latitude_deg", "height_m", "temperature_c"});

  VirtualTerminalConfig c = std::move(base);
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) bad_field("seed", "must be a non-negative integer");
    c.seed = j["seed"].get<std::uint64_t>();
  }
  if (j.contains("output_rate_hz")) c.output_rate_hz = number_within(j["output_rate_hz"], "output_rate_hz", 1.0, 2000.0, "Hz");
  if (j.contains("latitude_deg")) c.latitude_rad = core::deg_to_rad(number_within(j["latitude_deg"], "latitude_deg", -90.0, 90.0, "°"));
  if (j.contains("height_m")) c.height_m = number_within(j["height_m"], "height_m", -12000.0, 100000.0, "m");
  if (j.contains("temperature_c")) c.temperature_c = number_within(j["temperature_c"], "temperature_c", -60.0, 125.0, "°C");

  if (j.contains("gyro")) {
    const json& g = j["gyro"];
    object_with_keys(g, "gyro", {"scale_factor_ppm", "bias_dph", "misalignment_arcsec", "arw_dpsh"});
    if (g.contains("scale_factor_ppm")) {
      const Eigen::Vector3d ppm = vec3_below(g["scale_factor_ppm"], "gyro.scale_factor_ppm", 1e5, "ppm");
      for (int i = 0; i < 3; ++i) c.gyro.scale_factor_error[i] = core::ppm_to_ratio(ppm[i]);
    }
    if (g.contains("bias_dph")) {
      const Eigen::Vector3d dph = vec3_below(g["bias_dph"], "gyro.bias_dph", 1e5, "°/h");
      for (int i = 0; i < 3; ++i) c.gyro.bias_radps[i] = core::dph_to_radps(dph[i]);
    }
    if (g.contains("misalignment_arcsec")) {
      const json& m = g["misalignment_arcsec"];
      // L_ij: coupling of rotation about body axis j into gyro i (core/imu_error_model.hpp).
      struct Entry { const char* key; int row, col; };
      constexpr Entry entries[] = {{"yx", 1, 0}, {"zx", 2, 0}, {"xy", 0, 1}, {"zy", 2, 1}, {"xz", 0, 2}, {"yz", 1, 2}};
      object_with_keys(m, "gyro.misalignment_arcsec", {"yx", "zx", "xy", "zy", "xz", "yz"});
      for (const auto& e : entries) {
        if (!m.contains(e.key)) continue;
        const std::string path = std::string("gyro.misalignment_arcsec.") + e.key;
        const double arcsec = number(m[e.key], path);
        // 10° is far beyond any fixture or sensor (SPEC §5: 0.001–0.1°): a typo.
        if (!(std::abs(arcsec) <= 36000.0)) bad_field(path, "must be within ±36000″ (10°), got " + fmt(arcsec));
        c.gyro.misalignment_rad(e.row, e.col) = core::arcsec_to_rad(arcsec);
      }
    }
    if (g.contains("arw_dpsh")) {
      const double arw = number(g["arw_dpsh"], "gyro.arw_dpsh");
      if (!(arw >= 0.0 && arw < 100.0)) bad_field("gyro.arw_dpsh", "must be within 0…100 °/√h, got " + fmt(arw));
      c.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(arw);
    }
  }
  if (j.contains("accel")) {
    const json& a = j["accel"];
    object_with_keys(a, "accel", {"bias_mg"});
    if (a.contains("bias_mg")) {
      const Eigen::Vector3d mg = vec3_below(a["bias_mg"], "accel.bias_mg", 1000.0, "mg");
      c.accel_bias_mps2 = mg * 1e-3 * core::kStandardGravity_mps2;
    }
  }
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

void check_config(const VirtualTerminalConfig& c) {
  if (!(c.output_rate_hz >= 1.0 && c.output_rate_hz <= 2000.0))
    throw std::invalid_argument("virtual terminal: output rate must be within 1…2000 Hz, got " + fmt(c.output_rate_hz));
  if (!(std::abs(c.latitude_rad) <= core::kPi / 2)) throw std::invalid_argument("virtual terminal: latitude must be within ±90°");
  if (!c.accel_bias_mps2.allFinite()) throw std::invalid_argument("virtual terminal: accelerometer bias must be finite");
  if (!std::isfinite(c.temperature_c)) throw std::invalid_argument("virtual terminal: temperature must be finite");
  if (c.port < 0 || c.port > 65535) throw std::invalid_argument("virtual terminal: port must be within 0…65535");
}

}  // namespace

struct VirtualTerminal::Impl {
  struct Session;

  explicit Impl(VirtualTerminalConfig c)
      : cfg((check_config(c), std::move(c))),
        period_ns(std::llround(1e9 / cfg.output_rate_hz)),
        omega_ie_n(core::earth_rate_enu_radps(cfg.latitude_rad)),
        gravity_mps2(core::normal_gravity_mps2(cfg.latitude_rad, cfg.height_m)),
        synth(cfg.gyro, cfg.seed),
        garbage_rng(cfg.seed ^ 0x9E3779B97F4A7C15ull) {}

  const VirtualTerminalConfig cfg;
  const std::int64_t period_ns;  ///< sample period rounded to whole ns (exact for every rate dividing 1 s)
  const Eigen::Vector3d omega_ie_n;
  const double gravity_mps2;

  // ── physics side (physics thread, set_mounting callers) ──
  mutable std::mutex phys_mu;
  core::AxisUp mount = core::AxisUp::PlusZ;
  core::GyroSynthesizer synth;
  std::mt19937_64 garbage_rng;
  bool have_prev = false;
  core::GpsTimeNs prev_t1 = 0;
  core::GpsTimeNs accum_start = 0, next_epoch = 0;
  std::int64_t covered_ns = 0;
  Eigen::Vector3d sum_omega_dt = Eigen::Vector3d::Zero();  ///< ∫ω_ib_b dt [rad]
  Eigen::Vector3d sum_f_dt = Eigen::Vector3d::Zero();      ///< ∫f_b dt [m/s]

  std::atomic<bool> silent{false}, garbage{false};
  std::atomic<std::uint64_t> sent{0}, slow_clients_dropped{0}, outbox_dropped{0};

  // ── hand-over to the io thread ──
  std::mutex out_mu;
  std::string outbox;
  bool flush_posted = false;
  bool running = false;  ///< under out_mu

  // ── network side (io thread only, except start/stop when it is not running) ──
  asio::io_context io;
  tcp::acceptor acceptor{io};
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  std::set<std::shared_ptr<Session>> sessions;
  std::thread io_thread;
  std::future<void> io_done;
  std::atomic<int> bound_port{0};

  // A client connection: receives every sentence, in order; its input is read
  // only to notice that it went away.
  struct Session : std::enable_shared_from_this<Session> {
    Session(Impl& o, tcp::socket s) : owner(o), socket(std::move(s)) {}
    Impl& owner;
    tcp::socket socket;
    std::deque<std::shared_ptr<const std::string>> out;
    std::size_t queued_bytes = 0;
    bool writing = false, closing = false, dropped = false;
    std::array<char, 256> rx{};

    void start() { do_read(); }

    void do_read() {
      socket.async_read_some(asio::buffer(rx), [self = shared_from_this()](const boost::system::error_code& ec, std::size_t) {
        if (ec) {
          if (!self->closing) self->drop();
          return;
        }
        self->do_read();
      });
    }

    void enqueue(const std::shared_ptr<const std::string>& buf) {
      if (closing) return;
      if (queued_bytes + buf->size() > kMaxClientBacklogBytes) {
        ++owner.slow_clients_dropped;
        drop();
        return;
      }
      out.push_back(buf);
      queued_bytes += buf->size();
      if (!writing) do_write();
    }

    void do_write() {
      writing = true;
      // The handler owns the buffer in flight: drop() may clear the queue before the
      // write completes (the client hung up while we were sending).
      auto buf = out.front();
      asio::async_write(socket, asio::buffer(*buf),
                        [self = shared_from_this(), buf](const boost::system::error_code& ec, std::size_t) {
                          self->on_write(ec);
                        });
    }

    void on_write(const boost::system::error_code& ec) {
      writing = false;
      if (dropped) return;  // the queue is gone; a write may still have completed without error
      if (ec) {
        drop();  // the client went away (or we closed it): quiet
        return;
      }
      queued_bytes -= out.front()->size();
      out.pop_front();
      if (!out.empty()) do_write();
      else if (closing) finish_close();
    }

    /// Orderly close: send what is queued, then FIN.
    void begin_close() {
      closing = true;
      if (!writing) finish_close();
    }

    void finish_close() {
      boost::system::error_code ignored;
      socket.shutdown(tcp::socket::shutdown_send, ignored);
      socket.close(ignored);
      owner.sessions.erase(shared_from_this());
    }

    void drop() {
      if (dropped) return;
      dropped = true;
      closing = true;
      boost::system::error_code ignored;
      socket.close(ignored);
      out.clear();
      queued_bytes = 0;
      owner.sessions.erase(shared_from_this());
    }
  };

  void do_accept() {
    acceptor.async_accept([this](const boost::system::error_code& ec, tcp::socket s) {
      if (!ec) {
        boost::system::error_code ignored;
        s.set_option(tcp::no_delay(true), ignored);
        auto session = std::make_shared<Session>(*this, std::move(s));
        sessions.insert(session);
        session->start();
      }
      if (ec != asio::error::operation_aborted && acceptor.is_open()) do_accept();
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
    // enqueue() may erase a session: iterate over a copy.
    const auto targets = sessions;
    for (const auto& s : targets) s->enqueue(buf);
  }

  /// Physics thread: never blocks on the network, only on this short lock.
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
      asio::post(io, [this] { flush(); });
    }
  }

  // ── physics ──

  void restart_accumulation(core::GpsTimeNs t) {
    sum_omega_dt.setZero();
    sum_f_dt.setZero();
    covered_ns = 0;
    accum_start = t;
    // Epochs are whole multiples of the period in GPS time.
    const std::int64_t k = t >= 0 ? t / period_ns : -((-t + period_ns - 1) / period_ns);
    next_epoch = (k + 1) * period_ns;
  }

  void on_motion(const PlateMotion& m) {
    std::lock_guard lk(phys_mu);
    const double dt_ns_f = m.dt_s * 1e9;
    if (!(dt_ns_f >= 1.0 && dt_ns_f < 1e12) || !m.C_plate_n.allFinite() || !m.omega_np_p_radps.allFinite()) {
      // A step the sensor cannot make sense of: never average across it.
      have_prev = false;
      return;
    }
    const core::GpsTimeNs t1 = m.t;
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
        // Only an interval covered from its start is a sample; the first,
        // partial one after a (re)start is not.
        if (accum_start == next_epoch - period_ns && covered_ns > 0) emit(next_epoch);
        restart_accumulation(next_epoch);
      }
    }
  }

  void emit(core::GpsTimeNs epoch) {
    const double covered_s = static_cast<double>(covered_ns) * 1e-9;
    core::ImuSample s;
    s.device_time_ns = epoch;
    // The sensor keeps sensing while silent, so the noise sequence depends on time only.
    s.gyro_radps = synth.sample(sum_omega_dt / covered_s, static_cast<double>(period_ns) * 1e-9);
    s.accel_mps2 = sum_f_dt / covered_s + cfg.accel_bias_mps2;
    s.temperature_c = cfg.temperature_c;
    if (silent.load()) return;
    std::string line = formats::format_gtimu(s);
    if (garbage.load()) {
      std::string text = garbage_for(line);
      text += line;
      deliver(std::move(text), 1);
    } else {
      deliver(std::move(line), 1);
    }
  }

  /// One piece of junk to put before `line` (half of the time nothing): bytes
  /// and broken sentences of the kinds a real serial link produces. Each piece
  /// either ends in a newline or is followed by the next sentence's '$', so
  /// the good sentences themselves are never damaged.
  std::string garbage_for(const std::string& line) {
    std::uniform_int_distribution<int> kind(0, 9);
    const int k = kind(garbage_rng);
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
        return formats::nmea_frame(line.substr(1, star - 1) + ",0");
      case 4:  // a sentence this terminal does not define, valid checksum
        return formats::nmea_frame("GTXYZ" + line.substr(6, star - 6));
      default: return {};
    }
  }

  // ── lifecycle ──

  void start() {
    if (io_thread.joinable()) throw std::runtime_error("virtual terminal: already started");
    io.restart();
    boost::system::error_code ec;
    const auto addr = asio::ip::make_address(cfg.host, ec);
    if (ec) throw std::runtime_error("virtual terminal: cannot listen on " + cfg.host + ":" + std::to_string(cfg.port) + " (not an IP address)");
    const tcp::endpoint ep(addr, static_cast<unsigned short>(cfg.port));
    acceptor.open(ep.protocol(), ec);
    if (!ec) acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
    if (!ec) acceptor.bind(ep, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) {
      boost::system::error_code ignored;
      acceptor.close(ignored);
      throw std::runtime_error("virtual terminal: cannot listen on " + cfg.host + ":" + std::to_string(cfg.port) + " (" + ec.message() + ")");
    }
    bound_port = acceptor.local_endpoint().port();
    {
      std::lock_guard lk(out_mu);
      outbox.clear();
      flush_posted = false;
      running = true;
    }
    work.emplace(asio::make_work_guard(io));
    do_accept();
    std::promise<void> done;
    io_done = done.get_future();
    io_thread = std::thread([this, done = std::move(done)]() mutable {
      io.run();
      done.set_value();
    });
  }

  void stop() noexcept {
    {
      std::lock_guard lk(out_mu);
      running = false;
    }
    if (!io_thread.joinable()) return;
    // Stop accepting, let every client receive what is queued, then FIN.
    asio::post(io, [this] {
      boost::system::error_code ignored;
      acceptor.close(ignored);
      const auto all = sessions;
      for (const auto& s : all) s->begin_close();
    });
    work.reset();
    // A client that does not read would hold its write open forever: deadline.
    if (io_done.wait_for(std::chrono::seconds(2)) != std::future_status::ready) io.stop();
    io_thread.join();
    sessions.clear();  // the io thread is gone: safe to drop what is left
    boost::system::error_code ignored;
    acceptor.close(ignored);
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

void VirtualTerminal::on_plate_motion(const PlateMotion& m) { impl_->on_motion(m); }

void VirtualTerminal::set_mounting(core::AxisUp o) {
  std::lock_guard lk(impl_->phys_mu);
  if (o == impl_->mount) return;
  impl_->mount = o;
  // A sample must not average two mountings: start a fresh interval now; the
  // next full interval is the next sample.
  if (impl_->have_prev) impl_->restart_accumulation(impl_->prev_t1);
}

core::AxisUp VirtualTerminal::mounting() const {
  std::lock_guard lk(impl_->phys_mu);
  return impl_->mount;
}

const VirtualTerminalConfig& VirtualTerminal::config() const { return impl_->cfg; }
std::uint64_t VirtualTerminal::sentences_sent() const { return impl_->sent.load(); }

void VirtualTerminal::set_silent(bool silent) { impl_->silent = silent; }
void VirtualTerminal::set_garbage(bool garbage) { impl_->garbage = garbage; }

}  // namespace navcal::drivers::emulators
