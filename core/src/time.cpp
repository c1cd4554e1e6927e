#include "navcal/core/time.hpp"

#include <cmath>
#include <limits>
#include <string>

namespace navcal::core {

GpsTimeNs gps_time_from_week_tow(int week, double tow_s) {
  if (week < 0) throw std::invalid_argument("GPS week must be ≥ 0, got " + std::to_string(week));
  // Weeks whose ns count would overflow int64 (from week 15250, year 2272) are rejected:
  // the multiplication below would otherwise be undefined behaviour.
  constexpr std::int64_t week_ns = kSecondsPerWeek * kNsPerSecond;
  if (week >= std::numeric_limits<std::int64_t>::max() / week_ns)
    throw std::invalid_argument("GPS week " + std::to_string(week) + " is beyond the int64 ns time scale");
  if (!(tow_s >= 0.0 && tow_s < static_cast<double>(kSecondsPerWeek)))
    throw std::invalid_argument("GPS seconds of week must be within [0, 604800), got " + std::to_string(tow_s));
  // Round the TOW to whole nanoseconds: text formats carry at most ns resolution.
  const auto tow_ns = static_cast<std::int64_t>(std::llround(tow_s * 1e9));
  return static_cast<std::int64_t>(week) * kSecondsPerWeek * kNsPerSecond + tow_ns;
}

GpsWeekTow week_tow_from_gps_time(GpsTimeNs t) {
  if (t < 0) throw std::invalid_argument("GPS time before the GPS epoch");
  constexpr std::int64_t week_ns = kSecondsPerWeek * kNsPerSecond;
  const auto week = t / week_ns;
  const auto rem = t % week_ns;
  return {static_cast<int>(week), static_cast<double>(rem) * 1e-9};
}

}  // namespace navcal::core
