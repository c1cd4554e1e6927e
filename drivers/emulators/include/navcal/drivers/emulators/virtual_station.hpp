#pragma once
// The virtual station: one physical world (table kinematics, earth rate and
// gravity at the lab, the simulator's scenario, on a clock at N× real time)
// exposing its devices on loopback through the same protocols as hardware: a
// CALTT-3 Modbus TCP server, a GSIM/1 simulator (with its IMU output port), and
// a terminal streaming $GTIMU, $GPFPD or #INSPVAXA over TCP with its SDK control
// port. The terminal senses the table's plate and takes the simulator's IMU and
// GNSS fixes (the in-process stand-in for the IMU cable and the RF); which IMU it
// navigates with is chosen over its SDK link, as on hardware. The virtual
// fixture re-mounts the terminal on the plate when a procedure asks (a real
// station prompts instead).
#include <algorithm>
#include <memory>
#include <string>

#include "navcal/drivers/emulators/environment_emulator.hpp"
#include "navcal/drivers/emulators/gsim_emulator.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"
#include "navcal/drivers/fixture.hpp"

namespace navcal::drivers::emulators {

struct VirtualStationConfig {
  std::string id = "virtual-1";
  double speed = 1.0;                  ///< virtual seconds per real second
  double latitude_rad = 0.6964;        ///< the lab (39.9° N, 116.4° E by default)
  double longitude_rad = 2.0315;
  double height_m = 50.0;
  TurntableEmulatorConfig turntable;   ///< host/port default to loopback, ephemeral
  VirtualTerminalConfig terminal;      ///< latitude/longitude/height are overwritten with the station's
  GsimEmulatorConfig simulator;        ///< host/ports default to loopback, ephemeral
  EnvironmentEmulatorConfig environment;  ///< the lab's air (a Modbus TCP T/RH transmitter)
  /// The clock starts at GPS time now, or at this time tag if it is later: a
  /// station restarted after running ahead of real time continues from the
  /// last time tag it recorded, so a record never sees time go backwards (a
  /// real terminal's GPS time never does).
  core::GpsTimeNs clock_not_before_ns = 0;
};

/// Current GPS time from the system clock (UTC + 18 s leap seconds, as of 2017).
core::GpsTimeNs gps_now_from_system_clock();

class VirtualFixture final : public Fixture {
 public:
  explicit VirtualFixture(VirtualTerminal& t) : terminal_(t) {}
  void mount(core::AxisUp o) override { terminal_.set_mounting(o); }
  core::AxisUp mounted() const override { return terminal_.mounting(); }

 private:
  VirtualTerminal& terminal_;
};

class VirtualStation {
 public:
  explicit VirtualStation(VirtualStationConfig cfg);
  ~VirtualStation();
  VirtualStation(const VirtualStation&) = delete;
  VirtualStation& operator=(const VirtualStation&) = delete;

  void start();           ///< binds every device; throws std::runtime_error
  void stop() noexcept;

  const VirtualStationConfig& config() const { return cfg_; }
  /// The clock at the configured speed while a job uses the station, at real
  /// time (or the configured speed, if slower) while it idles: an idle station
  /// then costs 1/speed of the CPU, and its time still never goes backwards.
  /// A station starts at its configured speed.
  void set_in_use(bool in_use) { clock_->set_speed(in_use ? cfg_.speed : std::min(cfg_.speed, 1.0)); }
  const VirtualClock& clock() const { return *clock_; }
  TurntableEmulator& turntable() { return *turntable_; }
  VirtualTerminal& terminal() { return *terminal_; }
  GsimEmulator& simulator() { return *simulator_; }
  EnvironmentEmulator& environment() { return *environment_; }
  std::string environment_endpoint() const { return environment_->endpoint(); }
  Fixture& fixture() { return *fixture_; }
  std::string turntable_endpoint() const { return turntable_->endpoint(); }
  std::string terminal_endpoint() const { return terminal_->endpoint(); }
  std::string terminal_sdk_endpoint() const { return terminal_->sdk_endpoint(); }
  std::string simulator_endpoint() const { return simulator_->endpoint(); }
  /// The simulated IMU's serial output (empty when the simulator has no IMU port).
  std::string simulator_imu_endpoint() const { return simulator_->imu_port() > 0 ? simulator_->imu_endpoint() : std::string(); }

 private:
  VirtualStationConfig cfg_;
  std::shared_ptr<VirtualClock> clock_;
  std::unique_ptr<VirtualTerminal> terminal_;
  std::unique_ptr<TurntableEmulator> turntable_;
  std::unique_ptr<GsimEmulator> simulator_;
  std::unique_ptr<EnvironmentEmulator> environment_;
  std::unique_ptr<VirtualFixture> fixture_;
  bool started_ = false;
};

}  // namespace navcal::drivers::emulators
