#pragma once
// Validation and normalisation of a job request (POST /api/v1/jobs). Pure: no
// I/O, so every refusal is unit-testable. Defaults are filled in, so the stored
// request says exactly what was run.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace navcal::server::jobs {

/// Calibration items of SPEC §7.1 (plus accel and bias_stability), by identity.
const std::vector<std::string>& known_items();
/// Items this version can run.
const std::vector<std::string>& runnable_items();

/// Parameters of the scale-factor item (SPEC §7.2.2), edge units in the names.
struct ScaleFactorParams {
  std::vector<double> rates_dps{5, 10, 20, 50, 100, 200};  ///< magnitudes; ± of each is run
  std::vector<std::string> orientations{"+x", "+y", "+z"};  ///< body axis up, in turn
  double min_record_s = 10;   ///< at least this long, and a whole number of turns
  double settle_s = 2;        ///< after at-rate, before recording (device time)
  double accel_dps2 = 50;     ///< table acceleration limit for rate changes
  nlohmann::json to_json() const;
};

struct JobRequest {
  std::string station;
  std::vector<std::string> items;
  ScaleFactorParams scale_factor;
  nlohmann::json to_json() const;   ///< normalised, defaults filled
};

/// Limits the request is checked against (from the station).
struct RequestLimits {
  double inner_rate_limit_dps = 400;
};

/// Throws ApiError(400) naming the field as a JSON pointer for anything wrong
/// (types, unknown keys, ranges); the station's existence is checked by the caller.
JobRequest parse_job_request(const nlohmann::json& body, const RequestLimits& limits);

/// Whole turns recorded at `rate_dps` so that the record lasts ≥ min_record_s.
int turns_for(double rate_dps, double min_record_s);

}  // namespace navcal::server::jobs
