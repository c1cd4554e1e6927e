#pragma once
// Time tags: int64 nanoseconds since the GPS epoch (1980-01-06 00:00:00 GPST).
#include <cstdint>
#include <stdexcept>

namespace navcal::core {

using GpsTimeNs = std::int64_t;

inline constexpr std::int64_t kNsPerSecond = 1'000'000'000;
inline constexpr std::int64_t kSecondsPerWeek = 604'800;

/// GPS week number and seconds of week → ns since the GPS epoch.
/// Throws std::invalid_argument for a negative week or a TOW outside [0, 604800).
GpsTimeNs gps_time_from_week_tow(int week, double tow_s);

/// Inverse of gps_time_from_week_tow.
struct GpsWeekTow {
  int week;
  double tow_s;
};
GpsWeekTow week_tow_from_gps_time(GpsTimeNs t);

/// Duration in seconds between two time tags (b − a).
inline constexpr double seconds_between(GpsTimeNs a, GpsTimeNs b) {
  return static_cast<double>(b - a) * 1e-9;
}

}  // namespace navcal::core
