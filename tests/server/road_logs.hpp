#pragma once
// Two logs of one drive for the road method: the reference system's as
// NovAtel #INSPVAXA lines and the terminal's as $GPFPD lines, 10 Hz. The
// terminal is off by a known amount: `north_m` north and `up_m` up in
// position, `heading_deg` in heading; so formula (3) gives √(north² + up²)
// and the heading RMS is `heading_deg`.
#include <cmath>
#include <string>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/core/time.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/formats/novatel.hpp"

namespace navcal::roadtest {

struct RoadLogs {
  std::string reference, terminal;
};

inline RoadLogs road_logs(int epochs, double north_m, double up_m, double heading_deg, long gps_week = 2345) {
  RoadLogs out;
  constexpr double kLat0 = 39.9, kLon0 = 116.3, kH0 = 50.0, kR = 6378137.0;
  const core::GpsTimeNs t0 = (static_cast<core::GpsTimeNs>(gps_week) * core::kSecondsPerWeek + 100000) * core::kNsPerSecond;
  double e = 0, n = 0;
  for (int i = 0; i < epochs; ++i) {
    const double ts = i * 0.1;
    // 10 m/s with a slow weave of the heading, so the velocity varies.
    const double heading = core::deg_to_rad(45.0 + 20.0 * std::sin(ts / 20.0));
    const double speed = 10.0;
    core::NavEpoch ref;
    ref.t = t0 + static_cast<core::GpsTimeNs>(i) * 100'000'000;
    ref.lat_rad = core::deg_to_rad(kLat0) + n / kR;
    ref.lon_rad = core::deg_to_rad(kLon0) + e / (kR * std::cos(core::deg_to_rad(kLat0)));
    ref.height_m = kH0;
    ref.v_enu_mps = {speed * std::sin(heading), speed * std::cos(heading), 0.0};
    ref.heading_rad = heading;
    ref.pitch_rad = 0.0;
    ref.roll_rad = 0.0;
    ref.solution = core::NavSolution::RtkFixed;
    out.reference += drivers::formats::format_inspvaxa(ref);
    core::NavEpoch dut = ref;
    dut.lat_rad += north_m / kR;
    dut.height_m += up_m;
    dut.heading_rad += core::deg_to_rad(heading_deg);
    out.terminal += drivers::formats::format_gpfpd(dut, 0x05);
    e += ref.v_enu_mps.x() * 0.1;
    n += ref.v_enu_mps.y() * 0.1;
  }
  return out;
}

}  // namespace navcal::roadtest
