#include "navcal/core/turntable_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <map>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "navcal/core/units.hpp"

namespace navcal::core {

namespace {

const char* const kAxisName[3] = {"X", "Y", "Z"};
const char* const kAxisLower[3] = {"x", "y", "z"};

bool valid_test(TurntableTest t) {
  const int v = static_cast<int>(t);
  return v >= 0 && v <= 3;
}
bool valid_orientation(AxisUp o) {
  const int v = static_cast<int>(o);
  return v >= 0 && v <= 5;
}

std::string step_label(const std::string& step) { return "step '" + step + "'"; }

struct MeanAndSpread {
  Eigen::Vector3d mean;
  Eigen::Vector3d std_of_mean;
};

MeanAndSpread mean_and_spread(const std::vector<Eigen::Vector3d>& v) {
  const double n = static_cast<double>(v.size());
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& x : v) sum += x;
  const Eigen::Vector3d mean = sum / n;
  Eigen::Vector3d ss = Eigen::Vector3d::Zero();
  for (const auto& x : v) ss += (x - mean).cwiseAbs2();
  return {mean, (ss / (n - 1.0)).cwiseSqrt() / std::sqrt(n)};
}

double circular_mean(const std::vector<double>& a) {
  double s = 0.0;
  double c = 0.0;
  for (double x : a) {
    s += std::sin(x);
    c += std::cos(x);
  }
  return std::atan2(s, c);
}

std::size_t distinct(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return static_cast<std::size_t>(std::unique(v.begin(), v.end()) - v.begin());
}

struct Step {
  std::string name;
  std::vector<const TurntableRow*> rows;
};

/// Row-level checks, then grouping by step name in order of first appearance.
std::vector<Step> group_steps(std::span<const TurntableRow> rows) {
  std::vector<Step> steps;
  std::unordered_map<std::string, std::size_t> index;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const TurntableRow& row = rows[r];
    const std::string where = step_label(row.step) + ", record row " + std::to_string(r) + " (0-based)";
    if (row.step.empty()) throw std::invalid_argument("record row " + std::to_string(r) + ": empty step name");
    if (!valid_test(row.test))
      throw std::invalid_argument(where + ": unknown test (expected rate, four_position, six_position or static)");
    if (!valid_orientation(row.orientation))
      throw std::invalid_argument(where + ": unknown orientation (expected +x, -x, +y, -y, +z or -z)");
    if (!std::isfinite(row.time_s)) throw std::invalid_argument(where + ": time is not finite");
    if (!std::isfinite(row.heading_rad)) throw std::invalid_argument(where + ": heading is not finite");
    if (!std::isfinite(row.rate_radps)) throw std::invalid_argument(where + ": table rate is not finite");
    if (!row.gyro_radps.allFinite()) throw std::invalid_argument(where + ": gyro output is not finite");
    if (!row.accel_mps2.allFinite()) throw std::invalid_argument(where + ": accelerometer output is not finite");
    auto [it, inserted] = index.try_emplace(row.step, steps.size());
    if (inserted) steps.push_back(Step{row.step, {}});
    steps[it->second].rows.push_back(&row);
  }
  for (const Step& s : steps) {
    const TurntableRow& first = *s.rows.front();
    if (s.rows.size() < 2)
      throw std::invalid_argument(step_label(s.name) + " has " + std::to_string(s.rows.size()) +
                                  " row; a step needs at least 2 samples for its mean and Type A uncertainty");
    for (std::size_t k = 1; k < s.rows.size(); ++k) {
      const TurntableRow& row = *s.rows[k];
      if (row.test != first.test)
        throw std::invalid_argument(step_label(s.name) + " mixes tests " + std::string(to_string(first.test)) + " and " +
                                    std::string(to_string(row.test)) + "; give each test its own step name");
      if (row.orientation != first.orientation)
        throw std::invalid_argument(step_label(s.name) + " mixes orientations " +
                                    std::string(to_string(first.orientation)) + " and " +
                                    std::string(to_string(row.orientation)) + "; give each mounting its own step");
      const double prev = s.rows[k - 1]->time_s;
      if (row.time_s == prev)
        throw std::invalid_argument(step_label(s.name) + ": duplicated time " + std::to_string(row.time_s) +
                                    " s (rows " + std::to_string(k - 1) + " and " + std::to_string(k) +
                                    " of the step); remove the duplicate sample");
      if (row.time_s < prev)
        throw std::invalid_argument(step_label(s.name) + ": time goes backwards at row " + std::to_string(k) +
                                    " of the step (" + std::to_string(prev) + " s then " + std::to_string(row.time_s) +
                                    " s); sort the step by time");
    }
  }
  return steps;
}

}  // namespace

std::optional<TurntableTest> parse_turntable_test(std::string_view s) {
  if (s == "rate") return TurntableTest::Rate;
  if (s == "four_position") return TurntableTest::FourPosition;
  if (s == "six_position") return TurntableTest::SixPosition;
  if (s == "static") return TurntableTest::Static;
  return std::nullopt;
}

std::string_view to_string(TurntableTest t) {
  switch (t) {
    case TurntableTest::Rate: return "rate";
    case TurntableTest::FourPosition: return "four_position";
    case TurntableTest::SixPosition: return "six_position";
    case TurntableTest::Static: return "static";
  }
  return "?";
}

TurntableAnalysis analyze_turntable(std::span<const TurntableRow> rows, const Site& site,
                                    const TurntableAnalysisOptions& options) {
  const TurntableUncertaintyModel& model = options.uncertainty;
  model.validate();
  if (!(options.static_rate_tolerance_radps >= 0.0) || !std::isfinite(options.static_rate_tolerance_radps))
    throw std::invalid_argument("static rate tolerance must be finite and >= 0");
  if (!(std::abs(site.latitude_rad) <= kPi / 2))
    throw std::invalid_argument("site latitude must be finite and within ±90° (radians inside navcal)");
  if (!std::isfinite(site.height_m)) throw std::invalid_argument("site height is not finite");
  if (rows.empty()) throw std::invalid_argument("the turntable record has no rows");

  TurntableAnalysis out;
  out.gravity = local_gravity(site.latitude_rad, site.height_m, site.gravity_mps2, model);
  const double phi = site.latitude_rad;
  const double horizontal_earth_rate = kEarthRate_radps * std::cos(phi);
  const double vertical_earth_rate = kEarthRate_radps * std::sin(phi);

  const std::vector<Step> steps = group_steps(rows);

  std::vector<RatePoint> rate_points;
  std::vector<StaticPosition> four_positions;
  std::vector<AccelPosition> accel_positions;
  std::map<int, std::vector<Eigen::Vector3d>> six_pooled;  // AxisUp → accel samples
  std::map<int, std::string> six_pooled_labels;

  for (const Step& s : steps) {
    const TurntableRow& first = *s.rows.front();
    TurntableStepSummary sum;
    sum.step = s.name;
    sum.test = first.test;
    sum.orientation = first.orientation;
    sum.rows = static_cast<int>(s.rows.size());

    if (first.test == TurntableTest::Rate) {
      std::vector<TableSample> samples;
      samples.reserve(s.rows.size());
      for (const auto* r : s.rows) samples.push_back({r->time_s, r->rate_radps, r->gyro_radps});
      const WholeTurnMean w = whole_turn_mean(samples);
      std::vector<Eigen::Vector3d> acc;
      for (int k = 0; k < w.samples; ++k) acc.push_back(s.rows[static_cast<std::size_t>(k)]->accel_mps2);
      const MeanAndSpread a = mean_and_spread(acc);
      sum.samples_used = w.samples;
      sum.turns = w.turns;
      sum.mean_rate_radps = w.mean_rate_radps;
      sum.gyro_mean_radps = w.mean;
      sum.gyro_std_of_mean_radps = w.std_of_mean;
      sum.accel_mean_mps2 = a.mean;
      sum.accel_std_of_mean_mps2 = a.std_of_mean;
      if (w.turns == 0 && w.mean_rate_radps != 0.0)
        out.notes.push_back(step_label(s.name) + " covers less than one table turn (" +
                            std::to_string(rad_to_deg(w.covered_angle_rad)) +
                            "°): used whole; the horizontal earth rate it leaves is a Type B term of the misalignment");
      RatePoint p;
      p.label = s.name;
      p.orientation = first.orientation;
      p.input_rate_radps = vertical_sign(first.orientation) * (w.mean_rate_radps + vertical_earth_rate);
      p.mean_output_radps = w.mean;
      p.std_of_mean_radps = w.std_of_mean;
      p.samples = w.samples;
      p.uncancelled_horizontal_rate_half_width_radps = horizontal_earth_rate * w.uncancelled_fraction;
      rate_points.push_back(std::move(p));
    } else {
      std::vector<Eigen::Vector3d> gyro;
      std::vector<Eigen::Vector3d> acc;
      std::vector<double> headings;
      double rate_sum = 0.0;
      for (const auto* r : s.rows) {
        gyro.push_back(r->gyro_radps);
        acc.push_back(r->accel_mps2);
        headings.push_back(r->heading_rad);
        rate_sum += r->rate_radps;
      }
      const MeanAndSpread g = mean_and_spread(gyro);
      const MeanAndSpread a = mean_and_spread(acc);
      sum.samples_used = sum.rows;
      sum.heading_rad = circular_mean(headings);
      sum.mean_rate_radps = rate_sum / static_cast<double>(s.rows.size());
      sum.gyro_mean_radps = g.mean;
      sum.gyro_std_of_mean_radps = g.std_of_mean;
      sum.accel_mean_mps2 = a.mean;
      sum.accel_std_of_mean_mps2 = a.std_of_mean;
      const bool needs_rest = first.test == TurntableTest::FourPosition || first.test == TurntableTest::SixPosition;
      if (needs_rest && std::abs(sum.mean_rate_radps) > options.static_rate_tolerance_radps)
        throw std::invalid_argument(step_label(s.name) + " (" + std::string(to_string(first.test)) +
                                    ") has the table turning at " + std::to_string(radps_to_dps(sum.mean_rate_radps)) +
                                    " °/s; a static position needs the table at rest");
      if (first.test == TurntableTest::FourPosition) {
        four_positions.push_back({s.name, first.orientation, sum.heading_rad, g.mean, g.std_of_mean, sum.rows});
      } else if (first.test == TurntableTest::SixPosition) {
        accel_positions.push_back({s.name, up_in_body(first.orientation), a.mean, a.std_of_mean, sum.rows});
        auto& pool = six_pooled[static_cast<int>(first.orientation)];
        pool.insert(pool.end(), acc.begin(), acc.end());
        auto& lab = six_pooled_labels[static_cast<int>(first.orientation)];
        lab += (lab.empty() ? "" : "+") + s.name;
      }
    }
    out.steps.push_back(std::move(sum));
  }

  // --- gyro scale factor and misalignment from the rate steps -----------------
  std::array<std::size_t, 3> distinct_rates{};
  for (int v = 0; v < 3; ++v) {
    std::vector<double> x;
    for (const auto& p : rate_points)
      if (vertical_body_axis(p.orientation) == v) x.push_back(p.input_rate_radps);
    distinct_rates[static_cast<std::size_t>(v)] = distinct(x);
    if (x.empty()) continue;
    if (distinct_rates[static_cast<std::size_t>(v)] < 2)
      throw std::invalid_argument(std::string("the rate steps with ") + kAxisLower[v] +
                                  " vertical are all at one rate; scale factor and misalignment need ±rates "
                                  "(at least 2 different rates, 3 for the scale factor)");
    if (distinct_rates[static_cast<std::size_t>(v)] < 3) {
      out.notes.push_back(std::string("gyro ") + kAxisName[v] + " scale factor: the rate steps with " + kAxisLower[v] +
                          " vertical have only 2 distinct rates; the least-squares fit needs at least 3");
      continue;
    }
    ScaleFactorEstimator est(model.rate_accuracy);
    for (const auto& p : rate_points)
      if (vertical_body_axis(p.orientation) == v)
        est.add({p.input_rate_radps, p.mean_output_radps[v], p.std_of_mean_radps[v], p.samples});
    out.gyro_scale_factor[static_cast<std::size_t>(v)] = est.fit();
  }
  std::array<ScaleFactorInput, 3> K;
  const bool any_rate = !rate_points.empty();
  for (int i = 0; i < 3; ++i) {
    const auto& sf = out.gyro_scale_factor[static_cast<std::size_t>(i)];
    if (sf) {
      K[static_cast<std::size_t>(i)] = ScaleFactorInput::from_result(*sf);
    } else {
      K[static_cast<std::size_t>(i)] = ScaleFactorInput::nominal(model);
      if (any_rate || !four_positions.empty())
        out.notes.push_back(std::string("gyro ") + kAxisName[i] +
                            " scale factor not measured in this record: K = 1 with a nominal Type B is used "
                            "for the bias and misalignment");
    }
  }
  if (any_rate) {
    if (std::all_of(distinct_rates.begin(), distinct_rates.end(), [](std::size_t d) { return d >= 2; })) {
      out.gyro_misalignment = gyro_misalignment(rate_points, K, model);
    } else {
      std::string missing;
      for (int v = 0; v < 3; ++v)
        if (distinct_rates[static_cast<std::size_t>(v)] == 0) missing += std::string(missing.empty() ? "" : ", ") + kAxisLower[v];
      out.notes.push_back("gyro misalignment needs rate steps with each axis vertical; none with " + missing +
                          " vertical");
    }
  }

  // --- gyro bias --------------------------------------------------------------
  if (!four_positions.empty()) {
    if (!out.gyro_misalignment)
      out.notes.push_back("gyro bias: misalignment not measured in this record; L = 0 with a nominal Type B is used");
    out.gyro_bias = four_position_gyro_bias(four_positions, phi, K, out.gyro_misalignment, model);
  }

  // --- accelerometers -----------------------------------------------------------
  if (!accel_positions.empty()) {
    out.accel_fit = accel_twelve_parameter_fit(accel_positions, out.gravity, model);
    if (six_pooled.size() == 6) {
      std::vector<AccelPosition> six;
      for (const auto& [o, samples] : six_pooled) {
        const MeanAndSpread a = mean_and_spread(samples);
        six.push_back({six_pooled_labels[o], up_in_body(static_cast<AxisUp>(o)), a.mean, a.std_of_mean,
                       static_cast<int>(samples.size())});
      }
      out.accel_six_position = accel_six_position(six, out.gravity, model);
    } else {
      std::string missing;
      for (int o = 0; o < 6; ++o)
        if (!six_pooled.count(o))
          missing += std::string(missing.empty() ? "" : ", ") + std::string(to_string(static_cast<AxisUp>(o)));
      out.notes.push_back("accelerometer six-position formulas need ±x, ±y, ±z up; missing " + missing +
                          " (the 12-parameter fit is given instead)");
    }
  }
  if (!out.gravity.measured)
    out.notes.push_back("local gravity: WGS-84 normal gravity at the site's latitude and height");
  return out;
}

}  // namespace navcal::core
