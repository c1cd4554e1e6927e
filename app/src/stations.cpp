#include "navcal/app/stations.hpp"

#include <cctype>
#include <string>
#include <tuple>
#include <stdexcept>
#include <utility>

#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/gsim_simulator.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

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
  st->terminal_imu_rate_hz = vs.terminal().config().output_rate_hz;
  st->longitude_rad = cfg.longitude_rad;
  // The fixture is owned by the virtual station: an aliasing pointer with no owner.
  st->fixture = std::shared_ptr<drivers::Fixture>(std::shared_ptr<void>(), &vs.fixture());
  st->validation_truth_json = validation_truth(vs.terminal().config()).dump();
  return st;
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
