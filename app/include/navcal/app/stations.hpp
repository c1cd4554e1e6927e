#pragma once
// Where stations are assembled: the program's entry point builds each station
// (today the virtual ones) and hands it to the job engine as a
// server::jobs::Station of driver factories. The engine and the server never
// include an emulator; only this module, main and the tests do.
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::app {

/// {"terminal": {"seed", "output_rate_hz", "gyro": {"scale_factor_ppm", "K", "bias_dph",
/// "misalignment_arcsec": {"yx", …}, "arw_dpsh"}}}
nlohmann::json validation_truth(const drivers::emulators::VirtualTerminalConfig& c);

/// The runner's view of a virtual station: drivers that reach its loopback
/// devices through the same protocols as hardware (ModbusTurntable over CALTT-3,
/// TcpTerminalLink over $GTIMU), its self-mounting fixture, and its published
/// validation truth (the virtual terminal's error model in edge units).
/// `vs` must be started and must outlive the entry.
std::shared_ptr<server::jobs::Station> virtual_station_entry(drivers::emulators::VirtualStation& vs);

/// The hardware stations of a `navcal serve --stations FILE` file (JSON):
///   {"stations": [{"id", "name"?, "latitude_deg", "longitude_deg"?, "height_m",
///     "measured_g_mps2"?, "inner_rate_limit_dps"?,
///     "turntable"?: {"host", "port"?, "unit_id"?, "response_timeout_ms"?},
///     "terminal": {"link": "tcp", "host", "port"} | {"link": "serial", "device", "baud"?},
///     "imu_rate_hz"?, "control"?: {"host", "port"},
///     "simulator"?: {"host", "port"?},
///     "environment"?: {"host", "port"?, "unit_id"?, "registers"?: "input"|"holding",
///                      "temperature_register"?, "humidity_register"?,
///                      "temperature_scale_c"?, "humidity_scale_pct"?}}]}
/// A hardware station has no self-mounting fixture: each re-mount is an
/// operator prompt. Throws std::invalid_argument naming the field as a JSON
/// pointer ("/stations/0/terminal/baud: …") for anything wrong.
std::vector<std::shared_ptr<server::jobs::Station>> hardware_stations_from_json(const std::string& text);

/// N independent virtual stations, "virtual-1" … "virtual-N": each its own
/// world, clock, devices on their own loopback ports, and terminal seed
/// (the base config's seed + i − 1), so their records differ.
class VirtualStations {
 public:
  VirtualStations(int count, const drivers::emulators::VirtualStationConfig& base);
  ~VirtualStations();
  VirtualStations(const VirtualStations&) = delete;
  VirtualStations& operator=(const VirtualStations&) = delete;

  void start();           ///< binds every device of every station; throws std::runtime_error
  void stop() noexcept;

  std::size_t size() const { return stations_.size(); }
  drivers::emulators::VirtualStation& at(std::size_t i) { return *stations_.at(i); }
  /// The engine's entries, one per station, in order (valid after start()).
  std::vector<std::shared_ptr<server::jobs::Station>> entries();

 private:
  std::vector<std::unique_ptr<drivers::emulators::VirtualStation>> stations_;
};

}  // namespace navcal::app
