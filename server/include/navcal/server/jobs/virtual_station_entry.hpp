#pragma once
// The runner's view of a virtual station: drivers that reach its loopback
// devices through the same protocols as hardware (ModbusTurntable over CALTT-3,
// TcpTerminalLink over $GTIMU), its self-mounting fixture, and its published
// validation truth (the virtual terminal's error model in edge units).
#include <memory>

#include <nlohmann/json.hpp>

#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::server::jobs {

/// {"terminal": {"seed", "output_rate_hz", "gyro": {"scale_factor_ppm", "K", "bias_dph",
/// "misalignment_arcsec": {"yx", …}, "arw_dpsh"}}}
nlohmann::json validation_truth(const drivers::emulators::VirtualTerminalConfig& c);

/// The station entry for `vs`, which must be started and must outlive the entry.
std::shared_ptr<Station> virtual_station_entry(drivers::emulators::VirtualStation& vs);

}  // namespace navcal::server::jobs
