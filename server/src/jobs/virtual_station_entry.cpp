#include "navcal/server/jobs/virtual_station_entry.hpp"

#include <string>
#include <tuple>
#include <utility>

#include "navcal/core/units.hpp"
#include "navcal/drivers/modbus_turntable.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

namespace navcal::server::jobs {

namespace {

std::pair<std::string, int> split_endpoint(const std::string& ep) {
  const auto c = ep.rfind(':');
  return {ep.substr(0, c), std::stoi(ep.substr(c + 1))};
}

}  // namespace

nlohmann::json validation_truth(const drivers::emulators::VirtualTerminalConfig& c) {
  using namespace navcal::core;
  const auto& g = c.imu.gyro;
  const auto& a = c.imu.accel;
  const auto L = [&](int i, int j) { return rad_to_arcsec(g.misalignment_rad(i, j)); };
  const auto M = [&](int i, int j) { return rad_to_arcsec(a.misalignment_rad(i, j)); };
  constexpr double mg = 1e-3 * kStandardGravity_mps2;
  return {{"terminal",
           {{"seed", c.seed},
            {"output_rate_hz", c.output_rate_hz},
            {"gyro",
             {{"scale_factor_ppm",
               {ratio_to_ppm(g.scale_factor_error[0]), ratio_to_ppm(g.scale_factor_error[1]),
                ratio_to_ppm(g.scale_factor_error[2])}},
              {"K", {1 + g.scale_factor_error[0], 1 + g.scale_factor_error[1], 1 + g.scale_factor_error[2]}},
              {"bias_dph", {radps_to_dph(g.bias_radps[0]), radps_to_dph(g.bias_radps[1]), radps_to_dph(g.bias_radps[2])}},
              {"misalignment_arcsec",
               {{"yx", L(1, 0)}, {"zx", L(2, 0)}, {"xy", L(0, 1)}, {"zy", L(2, 1)}, {"xz", L(0, 2)}, {"yz", L(1, 2)}}},
              {"arw_dpsh", radpssqrt_to_dpsh(g.arw_radpsqrts)}}},
            {"accel",
             {{"scale_factor_ppm",
               {ratio_to_ppm(a.scale_factor_error[0]), ratio_to_ppm(a.scale_factor_error[1]),
                ratio_to_ppm(a.scale_factor_error[2])}},
              {"bias_mg", {a.bias_mps2[0] / mg, a.bias_mps2[1] / mg, a.bias_mps2[2] / mg}},
              {"misalignment_arcsec",
               {{"yx", M(1, 0)}, {"zx", M(2, 0)}, {"xy", M(0, 1)}, {"zy", M(2, 1)}, {"xz", M(0, 2)}, {"yz", M(1, 2)}}},
              {"vrw_mpsh", a.vrw_mpspsqrts * 60.0}}}}}};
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
  st->devices = {{"turntable", "caltt-3", tt}, {"terminal", "gtimu-tcp", term}};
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
  // The fixture is owned by the virtual station: an aliasing pointer with no owner.
  st->fixture = std::shared_ptr<drivers::Fixture>(std::shared_ptr<void>(), &vs.fixture());
  st->validation_truth_json = validation_truth(vs.terminal().config()).dump();
  return st;
}

}  // namespace navcal::server::jobs
