#include "navcal/app/stations.hpp"

#include <cctype>
#include <initializer_list>
#include <optional>
#include <string>
#include <tuple>
#include <stdexcept>
#include <utility>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/gsim_simulator.hpp"
#include "navcal/drivers/modbus_environment_sensor.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/serial_terminal_link.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"
#include "navcal/drivers/terminal_control.hpp"

namespace navcal::app {

using server::jobs::Station;

namespace {

std::pair<std::string, int> split_endpoint(const std::string& ep) {
  const auto c = ep.rfind(':');
  return {ep.substr(0, c), std::stoi(ep.substr(c + 1))};
}

}  // namespace

nlohmann::json validation_truth(const drivers::emulators::VirtualTerminalConfig& c) {
  // Every term of the terminal's own IMU, in the E.json form it is configured with.
  nlohmann::json terminal = nlohmann::json::parse(drivers::formats::imu_error_model_to_json(c.imu));
  const auto& k = c.imu.gyro.scale_factor_error;
  terminal["gyro"]["K"] = {1 + k[0], 1 + k[1], 1 + k[2]};
  terminal["seed"] = c.seed;
  terminal["output_format"] = std::string(drivers::emulators::to_string(c.output_format));
  terminal["output_rate_hz"] = c.output_rate_hz;
  terminal["imu_source"] = std::string(drivers::emulators::to_string(c.imu_source));
  // The grade its navigation filter is tuned for, where its GNSS antenna sits,
  // and the 1σ of its outage height hold (0 = none).
  terminal["filter_imu"] = nlohmann::json::parse(drivers::formats::imu_error_model_to_json(c.nav.filter_imu));
  terminal["lever_arm_m"] = {c.nav.lever_arm_b_m[0], c.nav.lever_arm_b_m[1], c.nav.lever_arm_b_m[2]};
  terminal["height_hold_sigma_m"] = c.nav.height_hold_sigma_m;
  return {{"terminal", terminal}};
}

std::shared_ptr<Station> virtual_station_entry(drivers::emulators::VirtualStation& vs) {
  auto st = std::make_shared<Station>();
  const auto& cfg = vs.config();
  st->id = cfg.id;
  st->name = "Virtual station (" + std::to_string(static_cast<int>(cfg.speed)) + "× real time)";
  st->kind = "virtual";
  st->latitude_rad = cfg.latitude_rad;
  st->height_m = cfg.height_m;
  st->inner_rate_limit_radps = core::dps_to_radps(cfg.turntable.rate_limit_dps[0]);
  const std::string tt = vs.turntable_endpoint(), term = vs.terminal_endpoint();
  // Every device an outside client can talk to directly. The terminal's stream is
  // named by the format it starts with (its SDK link can change it).
  std::string stream = std::string(drivers::emulators::to_string(vs.terminal().config().output_format)) + "-tcp";
  for (auto& ch : stream) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  st->devices = {{"turntable", "caltt-3", tt},
                 {"terminal", stream, term},
                 {"terminal", "ncsdk-tcp", vs.terminal_sdk_endpoint()},
                 {"simulator", "gsim-1", vs.simulator_endpoint()}};
  if (const std::string imu = vs.simulator_imu_endpoint(); !imu.empty())
    st->devices.push_back({"simulator", "gsim-imu-tcp", imu});  // the IMU "cable": $GTIMU or binary frames, per IMU_CONFIG
  st->make_turntable = [tt] {
    drivers::ModbusTurntableConfig c;
    std::tie(c.host, c.port) = split_endpoint(tt);
    // The emulated table shares the CPU with the job and the server (and, at high
    // virtual speed, with its own physics): allow it more time per reply than a
    // hardware table's 100 ms before a poll counts as failed.
    c.response_timeout_ms = 300;
    return std::make_unique<drivers::ModbusTurntable>(c);
  };
  st->make_terminal = [term] {
    drivers::TcpTerminalLinkConfig c;
    std::tie(c.host, c.port) = split_endpoint(term);
    return std::make_unique<drivers::TcpTerminalLink>(c);
  };
  const std::string sim = vs.simulator_endpoint(), sdk = vs.terminal_sdk_endpoint();
  st->make_simulator = [sim] {
    drivers::GsimSimulatorConfig c;
    std::tie(c.host, c.port) = split_endpoint(sim);
    return std::make_unique<drivers::GsimSimulator>(c);
  };
  st->make_terminal_control = [sdk] {
    drivers::TerminalControlConfig c;
    std::tie(c.host, c.port) = split_endpoint(sdk);
    return std::make_unique<drivers::TerminalControl>(c);
  };
  const std::string env = vs.environment_endpoint();
  st->devices.push_back({"environment", "modbus-th", env});
  st->make_environment_sensor = [env] {
    drivers::ModbusEnvironmentSensorConfig c;
    std::tie(c.host, c.port) = split_endpoint(env);
    return std::make_unique<drivers::ModbusEnvironmentSensor>(c);
  };
  st->terminal_imu_rate_hz = vs.terminal().config().output_rate_hz;
  st->longitude_rad = cfg.longitude_rad;
  // The fixture is owned by the virtual station: an aliasing pointer with no owner.
  st->fixture = std::shared_ptr<drivers::Fixture>(std::shared_ptr<void>(), &vs.fixture());
  st->validation_truth_json = validation_truth(vs.terminal().config()).dump();
  // The runner paces the station: its virtual speed while a job uses its
  // devices, real time while it idles (its idle physics, terminal and filter
  // would otherwise take most of a core at 400×, beside the jobs' analyses).
  vs.set_in_use(false);
  st->devices_in_use = [&vs](bool in_use) { vs.set_in_use(in_use); };
  return st;
}

namespace {

using nlohmann::json;

[[noreturn]] void bad_field(const std::string& at, const std::string& what) { throw std::invalid_argument(at + ": " + what); }

const json& object_at(const json& o, const std::string& key, const std::string& at) {
  const json& v = o.at(key);
  if (!v.is_object()) bad_field(at + "/" + key, "must be an object");
  return v;
}

void only_keys(const json& o, const std::string& at, std::initializer_list<const char*> allowed) {
  for (auto it = o.begin(); it != o.end(); ++it) {
    bool ok = false;
    std::string list;
    for (const char* a : allowed) {
      ok = ok || it.key() == a;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    if (!ok) bad_field(at + "/" + it.key(), "unknown field (allowed here: " + list + ")");
  }
}

double number_at(const json& o, const char* key, const std::string& at, double lo, double hi, std::optional<double> fallback = {}) {
  if (!o.contains(key)) {
    if (fallback) return *fallback;
    bad_field(at + "/" + key, "missing: a number within " + json(lo).dump() + "…" + json(hi).dump());
  }
  const json& v = o[key];
  if (!v.is_number() || !(v.get<double>() >= lo && v.get<double>() <= hi))
    bad_field(at + "/" + key, "must be a number within " + json(lo).dump() + "…" + json(hi).dump() + ", got " + v.dump());
  return v.get<double>();
}

int int_at(const json& o, const char* key, const std::string& at, int lo, int hi, std::optional<int> fallback = {}) {
  if (!o.contains(key)) {
    if (fallback) return *fallback;
    bad_field(at + "/" + key, "missing: a whole number within " + std::to_string(lo) + "…" + std::to_string(hi));
  }
  const json& v = o[key];
  if (!v.is_number_integer() || v.get<std::int64_t>() < lo || v.get<std::int64_t>() > hi)
    bad_field(at + "/" + key, "must be a whole number within " + std::to_string(lo) + "…" + std::to_string(hi) + ", got " + v.dump());
  return v.get<int>();
}

std::string string_at(const json& o, const char* key, const std::string& at, std::optional<std::string> fallback = {}) {
  if (!o.contains(key)) {
    if (fallback) return *fallback;
    bad_field(at + "/" + key, "missing: a non-empty string");
  }
  const json& v = o[key];
  if (!v.is_string() || v.get<std::string>().empty()) bad_field(at + "/" + key, "must be a non-empty string, got " + v.dump());
  return v.get<std::string>();
}

std::string endpoint_text(const std::string& host, int port) { return host + ":" + std::to_string(port); }

std::shared_ptr<Station> hardware_station(const json& s, const std::string& at) {
  if (!s.is_object()) bad_field(at, "must be an object");
  only_keys(s, at, {"id", "name", "latitude_deg", "longitude_deg", "height_m", "measured_g_mps2", "inner_rate_limit_dps",
                    "turntable", "terminal", "imu_rate_hz", "control", "simulator", "environment"});
  auto st = std::make_shared<Station>();
  st->id = string_at(s, "id", at);
  for (const char c : st->id)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
      bad_field(at + "/id", "may hold letters, digits, '-', '_' and '.' only (it is part of URLs), got \"" + st->id + "\"");
  st->name = string_at(s, "name", at, st->id);
  st->kind = "hardware";
  st->latitude_rad = core::deg_to_rad(number_at(s, "latitude_deg", at, -89, 89));
  st->longitude_rad = core::deg_to_rad(number_at(s, "longitude_deg", at, -180, 180, 0.0));
  st->height_m = number_at(s, "height_m", at, -500, 9000);
  if (s.contains("measured_g_mps2")) st->measured_g_mps2 = number_at(s, "measured_g_mps2", at, 9.7, 9.9);
  st->inner_rate_limit_radps = core::dps_to_radps(number_at(s, "inner_rate_limit_dps", at, 1, 2000, 400.0));
  st->terminal_imu_rate_hz = number_at(s, "imu_rate_hz", at, 1, 2000, 200.0);

  if (s.contains("turntable")) {
    const std::string a = at + "/turntable";
    const json& t = object_at(s, "turntable", at);
    only_keys(t, a, {"host", "port", "unit_id", "response_timeout_ms"});
    drivers::ModbusTurntableConfig c;
    c.host = string_at(t, "host", a);
    c.port = int_at(t, "port", a, 1, 65535, 502);
    c.unit_id = int_at(t, "unit_id", a, 0, 247, 1);
    c.response_timeout_ms = int_at(t, "response_timeout_ms", a, 10, 5000, 100);
    st->devices.push_back({"turntable", "caltt-3", endpoint_text(c.host, c.port)});
    st->make_turntable = [c] { return std::make_unique<drivers::ModbusTurntable>(c); };
  }
  {
    const std::string a = at + "/terminal";
    if (!s.contains("terminal")) bad_field(a, "missing: the terminal's link ({\"link\": \"tcp\", \"host\", \"port\"} or {\"link\": \"serial\", \"device\", \"baud\"})");
    const json& t = object_at(s, "terminal", at);
    const std::string link = string_at(t, "link", a);
    if (link == "tcp") {
      only_keys(t, a, {"link", "host", "port"});
      drivers::TcpTerminalLinkConfig c;
      c.host = string_at(t, "host", a);
      c.port = int_at(t, "port", a, 1, 65535);
      st->devices.push_back({"terminal", "tcp", endpoint_text(c.host, c.port)});
      st->make_terminal = [c] { return std::make_unique<drivers::TcpTerminalLink>(c); };
    } else if (link == "serial") {
      only_keys(t, a, {"link", "device", "baud"});
      drivers::SerialTerminalLinkConfig c;
      c.device = string_at(t, "device", a);
      c.baud_rate = int_at(t, "baud", a, 9600, 460800, 115200);
      if (!drivers::is_supported_baud_rate(c.baud_rate))
        bad_field(a + "/baud", "must be 9600, 19200, 38400, 57600, 115200, 230400 or 460800, got " + std::to_string(c.baud_rate));
      st->devices.push_back({"terminal", "serial", c.device + " " + std::to_string(c.baud_rate) + " 8N1"});
      st->make_terminal = [c] { return std::make_unique<drivers::SerialTerminalLink>(c); };
    } else {
      bad_field(a + "/link", "must be \"tcp\" or \"serial\", got \"" + link + "\"");
    }
  }
  if (s.contains("control")) {
    const std::string a = at + "/control";
    const json& t = object_at(s, "control", at);
    only_keys(t, a, {"host", "port"});
    drivers::TerminalControlConfig c;
    c.host = string_at(t, "host", a);
    c.port = int_at(t, "port", a, 1, 65535);
    st->devices.push_back({"terminal", "ncsdk-tcp", endpoint_text(c.host, c.port)});
    st->make_terminal_control = [c] { return std::make_unique<drivers::TerminalControl>(c); };
  }
  if (s.contains("simulator")) {
    const std::string a = at + "/simulator";
    const json& t = object_at(s, "simulator", at);
    only_keys(t, a, {"host", "port"});
    drivers::GsimSimulatorConfig c;
    c.host = string_at(t, "host", a);
    c.port = int_at(t, "port", a, 1, 65535, 4711);
    if (!st->make_terminal_control)
      bad_field(a, "a simulator needs the terminal's control link (/control) to switch it to the simulator's IMU (§7.2.5.1 c)");
    st->devices.push_back({"simulator", "gsim-1", endpoint_text(c.host, c.port)});
    st->make_simulator = [c] { return std::make_unique<drivers::GsimSimulator>(c); };
  }
  if (s.contains("environment")) {
    const std::string a = at + "/environment";
    const json& t = object_at(s, "environment", at);
    only_keys(t, a, {"host", "port", "unit_id", "registers", "temperature_register", "humidity_register", "temperature_scale_c",
                     "humidity_scale_pct"});
    drivers::ModbusEnvironmentSensorConfig c;
    c.host = string_at(t, "host", a);
    c.port = int_at(t, "port", a, 1, 65535, 502);
    c.unit_id = int_at(t, "unit_id", a, 0, 247, 1);
    const std::string regs = string_at(t, "registers", a, "input");
    if (regs != "input" && regs != "holding") bad_field(a + "/registers", "must be \"input\" or \"holding\", got \"" + regs + "\"");
    c.input_registers = regs == "input";
    c.temperature_register = int_at(t, "temperature_register", a, 0, 65535, 0);
    c.humidity_register = int_at(t, "humidity_register", a, 0, 65535, 1);
    c.temperature_scale_c = number_at(t, "temperature_scale_c", a, 1e-4, 10, 0.1);
    c.humidity_scale_pct = number_at(t, "humidity_scale_pct", a, 1e-4, 10, 0.1);
    st->devices.push_back({"environment", "modbus-th", endpoint_text(c.host, c.port)});
    st->make_environment_sensor = [c] { return std::make_unique<drivers::ModbusEnvironmentSensor>(c); };
  }
  return st;  // no fixture: each re-mount is put to the operator
}

}  // namespace

std::vector<std::shared_ptr<Station>> hardware_stations_from_json(const std::string& text) {
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) throw std::invalid_argument("not JSON (check the brackets and commas)");
  if (!j.is_object()) bad_field("", "must be an object {\"stations\": [...]}");
  only_keys(j, "", {"stations"});
  if (!j.contains("stations") || !j["stations"].is_array() || j["stations"].empty())
    bad_field("/stations", "must be a non-empty array of stations");
  std::vector<std::shared_ptr<Station>> out;
  for (std::size_t i = 0; i < j["stations"].size(); ++i) {
    const std::string at = "/stations/" + std::to_string(i);
    auto st = hardware_station(j["stations"][i], at);
    for (const auto& o : out)
      if (o->id == st->id) bad_field(at + "/id", "station \"" + st->id + "\" is listed twice");
    out.push_back(std::move(st));
  }
  return out;
}

VirtualStations::VirtualStations(int count, const drivers::emulators::VirtualStationConfig& base) {
  if (count < 1 || count > 256) throw std::invalid_argument("the number of virtual stations must be within 1…256");
  for (int i = 1; i <= count; ++i) {
    auto c = base;
    c.id = "virtual-" + std::to_string(i);
    c.terminal.seed = base.terminal.seed + static_cast<std::uint64_t>(i - 1);
    stations_.push_back(std::make_unique<drivers::emulators::VirtualStation>(c));
  }
}

VirtualStations::~VirtualStations() { stop(); }

void VirtualStations::start() {
  for (auto& s : stations_) s->start();
}

void VirtualStations::stop() noexcept {
  for (auto& s : stations_) s->stop();
}

std::vector<std::shared_ptr<Station>> VirtualStations::entries() {
  std::vector<std::shared_ptr<Station>> out;
  for (auto& s : stations_) out.push_back(virtual_station_entry(*s));
  return out;
}

}  // namespace navcal::app
