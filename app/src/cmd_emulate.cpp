// navcal emulate turntable|simulator|terminal: one virtual device on its own, speaking its
// wire protocol to anyone who connects, so a lab can test its own software
// against it and tests can exercise each protocol from outside.
//   turntable: the CALTT-3 Modbus TCP server (three axes, gimbal kinematics,
//              watchdog on wall-clock time: it supervises the link, not the physics);
//   simulator: the GSIM/1 server (JSON lines) with the simulated IMU's output port;
//   terminal:  $GTIMU, $GPFPD or #INSPVAXA ("\r\n"-terminated) to every TCP
//              client, from a terminal level and at rest on the bench, with its
//              SDK control port.
// All run until SIGINT or SIGTERM.
#include <pthread.h>

#include <cmath>
#include <csignal>
#include <cstdint>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>

#include "cli.hpp"
#include "navcal/core/orientation.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/emulators/resting_plate.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"

namespace navcal::cli {

namespace {

/// Blocks SIGINT and SIGTERM in this and every later thread; wait_for_shutdown() takes them.
sigset_t block_shutdown_signals() {
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  return sigs;
}

int wait_for_shutdown(sigset_t sigs, const std::string& what) {
  int sig = 0;
  sigwait(&sigs, &sig);
  std::cout << "navcal: " << what << " stopping (signal " << sig << ")" << std::endl;
  return 0;
}

double speed_flag(Flags& f) {
  const double speed = f.count("--speed") ? parse_double("--speed", f["--speed"]) : 1.0;
  if (!(speed >= 0.001 && speed <= 10000)) throw UsageError("--speed must be within 0.001…10000");
  return speed;
}

std::uint64_t seed_flag(Flags& f, std::uint64_t fallback) {
  if (!f.count("--seed")) return fallback;
  const double s = parse_double("--seed", f["--seed"]);
  if (!(s >= 0 && s <= 9.0e15 && s == std::floor(s))) throw UsageError("--seed must be a whole number ≥ 0");
  return static_cast<std::uint64_t>(s);
}

int emulate_turntable(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3, {"--listen", "--speed", "--watchdog-ms", "--seed"}, {});
  if (!f.count("--listen")) throw UsageError("emulate turntable needs --listen HOST:PORT (port 0 picks a free one)");
  drivers::emulators::TurntableEmulatorConfig cfg;
  std::tie(cfg.host, cfg.port) = parse_listen(f["--listen"]);
  cfg.seed = seed_flag(f, cfg.seed);
  if (f.count("--watchdog-ms")) {
    const double w = parse_double("--watchdog-ms", f["--watchdog-ms"]);
    if (!(w >= 50 && w <= 60000 && w == std::floor(w))) throw UsageError("--watchdog-ms must be a whole number 50…60000");
    cfg.watchdog_ms = static_cast<std::uint16_t>(w);
  }
  const double speed = speed_flag(f);
  const sigset_t sigs = block_shutdown_signals();
  auto clock = std::make_shared<drivers::emulators::VirtualClock>(speed, drivers::emulators::gps_now_from_system_clock());
  drivers::emulators::TurntableEmulator table(cfg, clock);
  try {
    table.start();
  } catch (const std::exception& e) {
    throw InputError("emulate turntable: cannot listen on " + f["--listen"] + ": " + e.what());
  }
  std::cout << "navcal: turntable emulator (caltt-3, Modbus TCP) listening on " << table.endpoint() << ", "
            << speed << "× real time, watchdog " << cfg.watchdog_ms << " ms (wall clock)" << std::endl;
  const int rc = wait_for_shutdown(sigs, "turntable emulator");
  table.stop();
  return rc;
}

int emulate_terminal(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3,
                       {"--listen", "--speed", "--rate-hz", "--latitude-deg", "--height-m", "--errors", "--mount",
                        "--heading-deg", "--seed"},
                       {});
  if (!f.count("--listen")) throw UsageError("emulate terminal needs --listen HOST:PORT (port 0 picks a free one)");
  drivers::emulators::VirtualTerminalConfig cfg;
  if (f.count("--errors")) {
    try {
      cfg = drivers::emulators::virtual_terminal_config_from_json(read_file(f["--errors"]));
    } catch (const std::invalid_argument& e) {
      throw InputError("--errors " + f["--errors"] + ": " + e.what());
    }
  }
  std::tie(cfg.host, cfg.port) = parse_listen(f["--listen"]);
  cfg.seed = seed_flag(f, cfg.seed);
  if (f.count("--rate-hz")) {
    cfg.output_rate_hz = parse_double("--rate-hz", f["--rate-hz"]);
    const double hi = drivers::emulators::max_output_rate_hz(cfg.output_format);
    if (!(cfg.output_rate_hz >= 1 && cfg.output_rate_hz <= hi))
      throw UsageError("--rate-hz must be within 1…" + std::to_string(static_cast<int>(hi)) + " for " +
                       std::string(drivers::emulators::to_string(cfg.output_format)) + " output");
  }
  const double lat_deg = f.count("--latitude-deg") ? parse_double("--latitude-deg", f["--latitude-deg"]) : 39.9;
  if (!(std::abs(lat_deg) <= 89.0)) throw UsageError("--latitude-deg must be within ±89°");
  cfg.latitude_rad = core::deg_to_rad(lat_deg);
  if (f.count("--height-m")) {
    cfg.height_m = parse_double("--height-m", f["--height-m"]);
    if (!(cfg.height_m >= -500 && cfg.height_m <= 9000)) throw UsageError("--height-m must be within −500…9000 m");
  }
  core::AxisUp mount = core::AxisUp::PlusZ;
  if (f.count("--mount")) {
    const auto m = core::parse_axis_up(f["--mount"]);
    if (!m) throw UsageError("--mount must be the body axis pointing up: +x, -x, +y, -y, +z or -z");
    mount = *m;
  }
  drivers::emulators::RestingPlateConfig plate_cfg;
  if (f.count("--heading-deg")) plate_cfg.heading_rad = core::deg_to_rad(parse_double("--heading-deg", f["--heading-deg"]));
  const double speed = speed_flag(f);

  const sigset_t sigs = block_shutdown_signals();
  auto clock = std::make_shared<drivers::emulators::VirtualClock>(speed, drivers::emulators::gps_now_from_system_clock());
  drivers::emulators::VirtualTerminal terminal(cfg);
  terminal.set_mounting(mount);
  drivers::emulators::RestingPlate plate(plate_cfg, clock,
                                         [&terminal](const drivers::emulators::PlateMotion& m) { terminal.on_plate_motion(m); });
  try {
    terminal.start();
  } catch (const std::exception& e) {
    throw InputError("emulate terminal: cannot listen on " + f["--listen"] + ": " + e.what());
  }
  plate.start();
  std::cout << "navcal: terminal emulator (" << (cfg.output_format == drivers::emulators::TerminalOutputFormat::Inspvaxa ? "#" : "$")
            << drivers::emulators::to_string(cfg.output_format) << " over TCP) listening on " << terminal.endpoint()
            << ", SDK control on " << terminal.sdk_endpoint() << ", "
            << cfg.output_rate_hz << " Hz, " << speed << "× real time, at rest on the bench at "
            << lat_deg << "° latitude, body axis " << core::to_string(mount) << " up" << std::endl;
  const int rc = wait_for_shutdown(sigs, "terminal emulator");
  plate.stop();  // no more motion reaches the terminal
  terminal.stop();
  return rc;
}


int emulate_simulator(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3, {"--listen", "--imu-listen", "--speed"}, {"--no-imu-port"});
  if (!f.count("--listen")) throw UsageError("emulate simulator needs --listen HOST:PORT (port 0 picks a free one)");
  if (f.count("--imu-listen") && f.count("--no-imu-port")) throw UsageError("--imu-listen and --no-imu-port exclude each other");
  drivers::emulators::GsimEmulatorConfig cfg;
  std::tie(cfg.host, cfg.port) = parse_listen(f["--listen"]);
  if (f.count("--no-imu-port")) {
    cfg.imu_port = -1;
  } else if (f.count("--imu-listen")) {
    std::string imu_host;
    std::tie(imu_host, cfg.imu_port) = parse_listen(f["--imu-listen"]);
    if (imu_host != cfg.host) throw UsageError("--imu-listen must use the same host as --listen (" + cfg.host + ")");
  }
  const double speed = speed_flag(f);
  const sigset_t sigs = block_shutdown_signals();
  auto clock = std::make_shared<drivers::emulators::VirtualClock>(speed, drivers::emulators::gps_now_from_system_clock());
  drivers::emulators::GsimEmulator sim(cfg, clock);
  try {
    sim.start();
  } catch (const std::exception& e) {
    throw InputError("emulate simulator: cannot listen on " + f["--listen"] + ": " + e.what());
  }
  std::cout << "navcal: simulator emulator (gsim-1, JSON lines over TCP) listening on " << sim.endpoint();
  if (cfg.imu_port >= 0) std::cout << ", simulated IMU output on " << sim.imu_endpoint();
  std::cout << ", " << speed << "× real time" << std::endl;
  const int rc = wait_for_shutdown(sigs, "simulator emulator");
  sim.stop();
  return rc;
}
}  // namespace

int cmd_emulate(int argc, char** argv) {
  const std::string what = argc > 2 ? argv[2] : "";
  if (what == "turntable") return emulate_turntable(argc, argv);
  if (what == "terminal") return emulate_terminal(argc, argv);
  if (what == "simulator") return emulate_simulator(argc, argv);
  throw UsageError(what.empty() ? "emulate needs turntable, simulator or terminal"
                                : "unknown device '" + what + "' (use turntable, simulator or terminal)");
}

}  // namespace navcal::cli
