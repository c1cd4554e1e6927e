#include "navcal/server/jobs/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <span>
#include <tuple>
#include <utility>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "navcal/core/allan.hpp"
#include "navcal/core/record_compare.hpp"
#include "navcal/core/uncertainty.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/time_tags.hpp"
#include "navcal/core/units.hpp"
#include "navcal/server/jobs/appearance.hpp"
#include "navcal/server/jobs/record_export.hpp"

namespace navcal::server::jobs {
namespace {

constexpr const char* kAxisNames[3] = {"x", "y", "z"};

nlohmann::json budget_json(const core::UncertaintyBudget& b, double scale) {
  nlohmann::json comps = nlohmann::json::array();
  for (const auto& c : b.components()) {
    comps.push_back({{"name", c.name},
                     {"type", c.type == core::UncertaintyType::A ? "A" : "B"},
                     {"standard_uncertainty", c.standard_uncertainty},
                     {"sensitivity", c.sensitivity},
                     {"contribution", c.contribution() * scale},
                     {"dof", std::isfinite(c.degrees_of_freedom) ? nlohmann::json(c.degrees_of_freedom) : nlohmann::json(nullptr)}});
  }
  const double nu = b.effective_degrees_of_freedom();
  return {{"components", comps},
          {"combined_standard_uncertainty", b.combined_standard_uncertainty() * scale},
          {"effective_dof", std::isfinite(nu) ? nlohmann::json(nu) : nlohmann::json(nullptr)},
          {"k", b.coverage_factor()},
          {"U", b.expanded_uncertainty() * scale}};
}

db::ResultRow row(Item item, const std::string& axis, const std::string& q, double value, const std::string& unit,
                  const core::UncertaintyBudget& b, double scale) {
  db::ResultRow r;
  r.item = std::string(to_string(item));
  r.axis = axis;
  r.quantity = q;
  r.value = value;
  r.unit = unit;
  r.U = b.components().empty() ? std::nan("") : b.expanded_uncertainty() * scale;
  r.k = b.components().empty() ? 2.0 : b.coverage_factor();
  r.budget_json = b.components().empty() ? "null" : budget_json(b, scale).dump();
  r.estimator_version = core::TurntableAnalysis::kVersion;
  return r;
}

db::ResultRow estimate_row(Item item, const std::string& axis, const std::string& q, const core::Estimate& e,
                           const std::string& unit, double scale) {
  return row(item, axis, q, e.value * scale, unit, e.budget, scale);
}

struct Pair {
  const char* name;
  int i, j;
};
constexpr Pair kPairs[] = {{"yx", 1, 0}, {"zx", 2, 0}, {"xy", 0, 1}, {"zy", 2, 1}, {"xz", 0, 2}, {"yz", 1, 2}};

std::string notes_of(const core::TurntableAnalysis& a) {
  std::string why;
  for (const auto& n : a.notes) why += (why.empty() ? "" : "; ") + n;
  return why.empty() ? std::string() : " (" + why + ")";
}

}  // namespace

core::Site site_of(const Station& station) { return core::Site{station.latitude_rad, station.height_m, station.measured_g_mps2}; }

core::TurntableAnalysisOptions turntable_options_of(const Station& station) {
  core::TurntableAnalysisOptions o;
  o.uncertainty.rate_accuracy = station.rate_accuracy;
  return o;
}

std::vector<db::ResultRow> turntable_results(const core::TurntableAnalysis& a, const JobRequest& req) {
  std::vector<db::ResultRow> rows;
  if (req.has(Item::ScaleFactor)) {
    const std::string params = req.scale_factor.to_json().dump();
    int axes = 0;
    for (int i = 0; i < 3; ++i) {
      if (!a.gyro_scale_factor[static_cast<std::size_t>(i)]) continue;
      const core::ScaleFactorResult& r = *a.gyro_scale_factor[static_cast<std::size_t>(i)];
      const std::string ax = kAxisNames[i];
      rows.push_back(row(Item::ScaleFactor, ax, "K", r.K, "1", r.K_budget, 1.0));
      rows.push_back(row(Item::ScaleFactor, ax, "K_error_ppm", r.K_error_ppm, "ppm", r.K_budget, 1e6));
      rows.push_back(row(Item::ScaleFactor, ax, "nonlinearity_ppm", r.nonlinearity_ppm, "ppm", r.nonlinearity_budget, 1.0));
      rows.push_back(row(Item::ScaleFactor, ax, "asymmetry_ppm", r.asymmetry_ppm, "ppm", r.asymmetry_budget, 1.0));
      ++axes;
    }
    if (axes == 0)
      throw std::invalid_argument("the record holds no axis with rate steps at 3 or more distinct rates, so no scale "
                                  "factor can be fitted" + notes_of(a));
    for (auto& r : rows) r.params_json = params;
  }
  const auto add = [&rows](std::vector<db::ResultRow> more, const std::string& params) {
    for (auto& r : more) r.params_json = params;
    rows.insert(rows.end(), more.begin(), more.end());
  };
  if (req.has(Item::Bias)) {
    if (!a.gyro_bias) throw std::invalid_argument("the record holds no four-position steps for the bias" + notes_of(a));
    std::vector<db::ResultRow> more;
    for (int i = 0; i < 3; ++i)
      more.push_back(estimate_row(Item::Bias, kAxisNames[i], "bias_dph", a.gyro_bias->bias_radps[static_cast<std::size_t>(i)],
                                  "°/h", core::radps_to_dph(1.0)));
    add(std::move(more), req.bias.to_json().dump());
  }
  if (req.has(Item::Misalignment)) {
    if (!a.gyro_misalignment)
      throw std::invalid_argument("the record holds no rate steps at 2 or more rates for every axis, which the "
                                  "misalignment needs" + notes_of(a));
    std::vector<db::ResultRow> more;
    for (const auto& p : kPairs)
      more.push_back(estimate_row(Item::Misalignment, p.name, "misalignment_arcsec", a.gyro_misalignment->at(p.i, p.j), "″",
                                  core::rad_to_arcsec(1.0)));
    add(std::move(more), req.misalignment.to_json().dump());
  }
  if (req.has(Item::Accel)) {
    // The specification's six-position formulas where the record has all six
    // directions; the 12-parameter fit otherwise.
    const core::AccelCalibration* c = a.accel_six_position ? &*a.accel_six_position : a.accel_fit ? &*a.accel_fit : nullptr;
    if (!c) throw std::invalid_argument("the record holds no six-position steps for the accelerometers" + notes_of(a));
    std::vector<db::ResultRow> more;
    for (int i = 0; i < 3; ++i)
      more.push_back(estimate_row(Item::Accel, kAxisNames[i], "bias_mps2", c->bias_mps2[static_cast<std::size_t>(i)], "m/s²", 1.0));
    for (int i = 0; i < 3; ++i) {
      const core::Estimate& K = c->scale_factor[static_cast<std::size_t>(i)];
      more.push_back(row(Item::Accel, kAxisNames[i], "K_error_ppm", (K.value - 1.0) * 1e6, "ppm", K.budget, 1e6));
    }
    for (const auto& p : kPairs)
      more.push_back(estimate_row(Item::Accel, p.name, "misalignment_arcsec", c->misalignment.at(p.i, p.j), "″",
                                  core::rad_to_arcsec(1.0)));
    nlohmann::json params = req.accel.to_json();
    params["method"] = a.accel_six_position ? "six_position" : "twelve_parameter_fit";
    add(std::move(more), params.dump());
  }
  return rows;
}

std::vector<db::ResultRow> bias_stability_results(std::span<const core::ImuSample> record,
                                                  const core::TurntableAnalysis& a, const BiasStabilityParams& p) {
  if (record.size() < 3) throw std::invalid_argument("the bias-stability record holds fewer than 3 samples");
  const core::TurntableAnalysisOptions nominal;
  std::vector<db::ResultRow> rows;
  const nlohmann::json params = p.to_json();
  constexpr core::ImuChannel kGyro[3] = {core::ImuChannel::GyroX, core::ImuChannel::GyroY, core::ImuChannel::GyroZ};
  constexpr core::ImuChannel kAccel[3] = {core::ImuChannel::AccelX, core::ImuChannel::AccelY, core::ImuChannel::AccelZ};
  const auto k_u = [&](const core::Estimate* K) {
    // The channel's K measured in this job, else 1 with the nominal half-width (rectangular).
    if (K) return std::pair{K->value, K->standard_uncertainty()};
    return std::pair{1.0, nominal.uncertainty.nominal_scale_factor_half_width / std::sqrt(3.0)};
  };
  for (int i = 0; i < 3; ++i) {
    const auto axis = static_cast<std::size_t>(i);
    core::BiasStabilityOptions o;
    o.smoothing_s = p.smoothing_s;
    core::Estimate gyro_k;
    const core::Estimate* gk = nullptr;
    if (a.gyro_scale_factor[axis]) {
      gyro_k.value = a.gyro_scale_factor[axis]->K;
      gyro_k.budget = a.gyro_scale_factor[axis]->K_budget;
      gk = &gyro_k;
    }
    std::tie(o.scale_factor, o.scale_factor_u) = k_u(gk);
    const core::BiasStability g = core::bias_stability(record, kGyro[i], o);
    rows.push_back(row(Item::BiasStability, kAxisNames[i], "gyro_bias_stability_dph", core::radps_to_dph(g.value), "°/h",
                       g.budget, core::radps_to_dph(1.0)));
    const core::AccelCalibration* ac = a.accel_six_position ? &*a.accel_six_position : a.accel_fit ? &*a.accel_fit : nullptr;
    std::tie(o.scale_factor, o.scale_factor_u) = k_u(ac ? &ac->scale_factor[axis] : nullptr);
    const core::BiasStability f = core::bias_stability(record, kAccel[i], o);
    rows.push_back(row(Item::BiasStability, kAxisNames[i], "accel_bias_stability_mps2", f.value, "m/s²", f.budget, 1.0));

    // The Allan deviation's noise terms with their 95 % intervals (read off the
    // curve; the interval is the budget, stated as such).
    core::AllanOptions ao;
    ao.confidence = 0.95;
    const core::AllanResult al = core::allan_deviation(record, kGyro[i], ao);
    const auto term = [&](const core::AllanNoiseTerm& t, const std::string& q, const std::string& unit, double scale) {
      db::ResultRow r;
      r.item = std::string(to_string(Item::BiasStability));
      r.axis = kAxisNames[i];
      r.quantity = q;
      r.unit = unit;
      r.value = t.value * scale;
      r.U = t.found ? std::max(t.high - t.value, t.value - t.low) * scale : std::nan("");
      r.k = 2.0;
      r.estimator_version = std::string("allan/1+") + core::TurntableAnalysis::kVersion;
      r.budget_json = nlohmann::json{{"method", "Allan deviation, 95 % confidence interval of the curve points (SP 1065)"},
                                     {"found", t.found},
                                     {"low", t.low * scale},
                                     {"high", t.high * scale},
                                     {"tau_min_s", t.tau_min_s},
                                     {"tau_max_s", t.tau_max_s},
                                     {"points", t.points}}
                          .dump();
      rows.push_back(std::move(r));
    };
    term(al.angle_random_walk, "angle_random_walk_dpsh", "°/√h", core::rad_to_deg(1.0) * 60.0);
    term(al.bias_instability, "bias_instability_dph", "°/h", core::radps_to_dph(1.0));
  }
  for (auto& r : rows) {
    nlohmann::json pj = params;
    pj["samples"] = record.size();
    r.params_json = pj.dump();
    if (r.estimator_version.empty()) r.estimator_version = core::TurntableAnalysis::kVersion;
  }
  return rows;
}

std::vector<db::ResultRow> appearance_results(std::span<const db::SampleStore::Event> operator_events) {
  std::vector<db::ResultRow> out;
  for (const auto& e : operator_events) {
    const nlohmann::json j = nlohmann::json::parse(e.json, nullptr, false);
    if (j.is_discarded() || !j.is_object()) throw std::invalid_argument("an operator event is not a JSON object");
    if (j.value("kind", "") != "answer") continue;
    const std::string id = j.value("id", "");
    if (id.rfind("appearance.", 0) != 0) continue;
    db::ResultRow r;
    r.item = std::string(to_string(Item::Appearance));
    r.axis = id.substr(11);
    r.quantity = "pass";
    r.value = j.value("answer", "") == "pass" ? 1.0 : 0.0;
    r.unit = "1";
    r.U = std::nan("");
    r.k = std::nan("");
    r.estimator_version = "checklist/1";
    r.params_json = nlohmann::json{{"prompt", id}, {"answer", j.value("answer", "")}, {"remark", j.value("remark", "")},
                                   {"by", j.value("by", "")}, {"t_ns", e.t_ns}}
                        .dump();
    r.budget_json = "null";
    out.push_back(std::move(r));
  }
  return out;
}

core::ImuErrorModel simulator_imu_model(std::span<const db::ResultRow> rows) {
  core::ImuErrorModel m;
  const auto axis = [](const std::string& a) { return a == "x" ? 0 : a == "y" ? 1 : a == "z" ? 2 : -1; };
  for (const auto& r : rows) {
    if (!std::isfinite(r.value)) continue;
    const int i = axis(r.axis);
    const Pair* pair = nullptr;
    for (const auto& pp : kPairs)
      if (r.axis == pp.name) pair = &pp;
    if (r.item == "scale_factor" && r.quantity == "K_error_ppm" && i >= 0) m.gyro.scale_factor_error[i] = r.value * 1e-6;
    if (r.item == "bias" && r.quantity == "bias_dph" && i >= 0) m.gyro.bias_radps[i] = core::dph_to_radps(r.value);
    if (r.item == "misalignment" && r.quantity == "misalignment_arcsec" && pair)
      m.gyro.misalignment_rad(pair->i, pair->j) = core::arcsec_to_rad(r.value);
    if (r.item == "accel" && r.quantity == "bias_mps2" && i >= 0) m.accel.bias_mps2[i] = r.value;
    if (r.item == "accel" && r.quantity == "K_error_ppm" && i >= 0) m.accel.scale_factor_error[i] = r.value * 1e-6;
    if (r.item == "accel" && r.quantity == "misalignment_arcsec" && pair)
      m.accel.misalignment_rad(pair->i, pair->j) = core::arcsec_to_rad(r.value);
  }
  // One white-noise level per triad: the largest of the three axes' ARW.
  for (const auto& r : rows)
    if (r.item == "bias_stability" && r.quantity == "angle_random_walk_dpsh" && std::isfinite(r.value) && r.value > 0)
      m.gyro.arw_radpsqrts = std::max(m.gyro.arw_radpsqrts, core::dpsh_to_radpssqrt(r.value));
  return m;
}

namespace {

constexpr const char* kNavVersion = "record_compare/1";

db::ResultRow nav_row(Item item, const std::string& axis, const std::string& q, double value, const std::string& unit,
                      const core::UncertaintyBudget& b, double scale, int run, const nlohmann::json& params) {
  db::ResultRow r = row(item, axis, q, value, unit, b, scale);
  r.estimator_version = kNavVersion;
  r.run = run;
  r.params_json = params.dump();
  return r;
}

struct SimRunRecord {
  int run = 0;
  nlohmann::json params;
  std::vector<core::NavEpoch> terminal, truth;
};

/// The epochs as `navcal analyze` reads them from the exported stream (0.1 mm,
/// 0.1 mm/s, 1e-7°): formats::nav_csv_round_trip is the navcal CSV writer and
/// reader without the text, so a job's results and an offline analysis of its
/// exported streams agree to the last bit.
std::vector<core::NavEpoch> as_exported(const std::vector<core::NavEpoch>& epochs) {
  std::vector<core::NavEpoch> out;
  out.reserve(epochs.size());
  for (const core::NavEpoch& e : epochs) {
    auto back = drivers::formats::nav_csv_round_trip(e);
    if (!back)
      throw std::invalid_argument("the stream does not survive its CSV export: the epoch at " + std::to_string(e.t) +
                                  " ns cannot be written or read back (a time tag outside GPS weeks 0…" +
                                  std::to_string(drivers::formats::kMaxGpsWeek) + ", an infinite value or an angle out of range)");
    if (!out.empty() && out.back().t == e.t)
      throw std::invalid_argument("the stream does not survive its CSV export: two epochs at " + std::to_string(e.t) +
                                  " ns, which its reader takes as one");
    back->host_steady_ns = e.host_steady_ns;  // not exported; not used by the comparison
    back->host_system_ns = e.host_system_ns;
    out.push_back(*back);
  }
  return out;
}

/// The recording windows of an item's simulator runs, read back from the store.
std::vector<SimRunRecord> simulator_runs(const std::shared_ptr<db::Database>& db, std::int64_t job_id, Item item) {
  const db::SampleStore store(db);
  std::vector<SimRunRecord> out;
  for (const auto& s : db::StepRepository(db).for_job(job_id)) {
    if (s.kind != "simulator_run" || s.item != to_string(item)) continue;
    SimRunRecord r;
    r.params = nlohmann::json::parse(s.params_json);
    r.run = r.params.value("run", static_cast<int>(out.size()) + 1);
    r.terminal = as_exported(store.read_nav(job_id, "terminal.nav", s.t_start_ns, s.t_end_ns));
    r.truth = as_exported(
        store.read_nav(job_id, "simulator.truth", s.t_start_ns - core::kNsPerSecond, s.t_end_ns + core::kNsPerSecond));
    if (r.terminal.size() < 2 || r.truth.size() < 2)
      throw std::invalid_argument(std::string(to_string(item)) + " run " + std::to_string(r.run) + ": the record holds " +
                                  std::to_string(r.terminal.size()) + " terminal epochs and " + std::to_string(r.truth.size()) +
                                  " truth epochs in its window");
    out.push_back(std::move(r));
  }
  if (out.empty()) throw std::invalid_argument(std::string("the record holds no simulator run of ") + std::string(to_string(item)));
  return out;
}

core::NavCompareOptions compare_options(const Station& station) {
  core::NavCompareOptions o;
  o.reference_uncertainty = station.simulator_truth_uncertainty;
  o.threads = 1;  // the runner's own thread; the results do not depend on it
  return o;
}

nlohmann::json run_params(const SimRunRecord& r, const core::NavRunResult& res) {
  nlohmann::json p = r.params;
  p["epochs"] = res.epochs;
  p["dropped_no_solution"] = res.dropped_no_solution;
  p["dropped_gap"] = res.dropped_gap;
  return p;
}

std::vector<db::ResultRow> nav_item_results(const std::shared_ptr<db::Database>& db, std::int64_t job_id, Item item,
                                            const JobRequest& req, const Station& station) {
  const Item recorded = item == Item::Attitude && attitude_shares_position_runs(req) ? Item::Position : item;
  const auto runs = simulator_runs(db, job_id, recorded);
  const auto opts = compare_options(station);
  std::vector<core::NavRunResult> res;
  std::vector<db::ResultRow> out;
  const double deg = core::rad_to_deg(1.0);
  for (const auto& r : runs) {
    core::NavRunResult x;
    try {
      x = core::compare_run(r.terminal, r.truth, opts);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string(to_string(item)) + " run " + std::to_string(r.run) + ": " + e.what());
    }
    const nlohmann::json p = run_params(r, x);
    if (item == Item::Velocity) {
      if (!x.has_velocity) throw std::invalid_argument("velocity run " + std::to_string(r.run) + ": no velocity to compare");
      out.push_back(nav_row(item, "3d", "deviation_mps", x.velocity.deviation_mps, "m/s", x.velocity.budget, 1.0, r.run, p));
    } else if (item == Item::Position) {
      if (!x.has_position) throw std::invalid_argument("position run " + std::to_string(r.run) + ": no position to compare");
      out.push_back(nav_row(item, "3d", "deviation_m", x.position.deviation_m, "m", x.position.budget, 1.0, r.run, p));
      out.push_back(nav_row(item, "h", "horizontal_rms_m", x.position.horizontal_rms_m, "m", x.position.horizontal_budget, 1.0, r.run, p));
      out.push_back(nav_row(item, "v", "vertical_rms_m", x.position.vertical_rms_m, "m", x.position.vertical_budget, 1.0, r.run, p));
    } else {
      if (!x.has_attitude) throw std::invalid_argument("attitude run " + std::to_string(r.run) + ": no attitude to compare");
      out.push_back(nav_row(item, "3d", "deviation_deg", x.attitude.deviation_rad * deg, "°", x.attitude.budget, deg, r.run, p));
      out.push_back(nav_row(item, "heading", "rms_deg", x.attitude.heading.rms * deg, "°", x.attitude.heading.rms_budget, deg, r.run, p));
      out.push_back(nav_row(item, "pitch", "rms_deg", x.attitude.pitch.rms * deg, "°", x.attitude.pitch.rms_budget, deg, r.run, p));
      out.push_back(nav_row(item, "roll", "rms_deg", x.attitude.roll.rms * deg, "°", x.attitude.roll.rms_budget, deg, r.run, p));
    }
    res.push_back(std::move(x));
  }
  if (res.size() >= 2) {
    const core::NavPrecision pr = core::precision_across_runs(res);
    const nlohmann::json p = {{"runs", pr.runs}};
    if (item == Item::Velocity)
      out.push_back(nav_row(item, "3d", "precision_mps", pr.velocity_mps, "m/s", pr.velocity_budget, 1.0, 0, p));
    else if (item == Item::Position)
      out.push_back(nav_row(item, "3d", "precision_m", pr.position_m, "m", pr.position_budget, 1.0, 0, p));
    else
      out.push_back(nav_row(item, "3d", "precision_deg", pr.attitude_rad * deg, "°", pr.attitude_budget, deg, 0, p));
  }
  return out;
}

/// The road test's options from the job's road parameters (edge units to SI).
core::RoadTestOptions road_options(const RoadParams& p) {
  core::RoadTestOptions o;
  o.compare.lever_arm_b_m = {p.lever_arm_body_m[0], p.lever_arm_body_m[1], p.lever_arm_body_m[2]};
  o.compare.lever_arm_enu_m = {p.lever_arm_enu_m[0], p.lever_arm_enu_m[1], p.lever_arm_enu_m[2]};
  auto& u = o.compare.reference_uncertainty;
  u.position_enu_m = {p.u_position_m[0], p.u_position_m[1], p.u_position_m[2]};
  u.velocity_enu_mps = {p.u_velocity_mps[0], p.u_velocity_mps[1], p.u_velocity_mps[2]};
  u.attitude_rad = {core::deg_to_rad(p.u_attitude_deg[0]), core::deg_to_rad(p.u_attitude_deg[1]), core::deg_to_rad(p.u_attitude_deg[2])};
  u.time_tag_s = p.u_time_tag_s;
  u.lever_arm_m = p.u_lever_arm_m;
  o.compare.threads = 1;
  return o;
}

/// The road items' results (§7.2.5.2 formula (3), §7.2.6 formula (6)) from the
/// two uploaded logs on the record, read as their CSV export reads back.
std::vector<db::ResultRow> road_results(const std::shared_ptr<db::Database>& db, std::int64_t job_id, const JobRequest& req) {
  const db::SampleStore store(db);
  const auto reference = as_exported(store.read_nav(job_id, "road.reference", INT64_MIN, INT64_MAX));
  const auto terminal = as_exported(store.read_nav(job_id, "road.terminal", INT64_MIN, INT64_MAX));
  if (reference.empty() || terminal.empty())
    throw std::invalid_argument("the record holds " + std::to_string(reference.size()) + " reference and " +
                                std::to_string(terminal.size()) + " terminal epochs of the road test: both logs are needed");
  core::RoadTestResult r;
  try {
    r = core::road_test(terminal, reference, road_options(req.road));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("road test: ") + e.what());
  }
  nlohmann::json p = {{"method", "road"},
                      {"points", r.points},
                      {"mean_speed_mps", r.mean_speed_mps},
                      {"error_frame", core::to_string(r.run.error_frame)},
                      {"station", {{"lat_deg", core::rad_to_deg(r.station.lat_rad)},
                                   {"lon_deg", core::rad_to_deg(r.station.lon_rad)},
                                   {"height_m", r.station.height_m}}},
                      {"dropped", {{"outside_reference", r.run.dropped_outside},
                                   {"reference_gap", r.run.dropped_gap},
                                   {"no_solution", r.run.dropped_no_solution}}}};
  nlohmann::json warnings = nlohmann::json::array();
  if (r.few_points_warning)
    warnings.push_back(std::to_string(r.points) + " points aligned; §7.2.5.2 suggests at least 1200");
  if (r.low_speed_warning) warnings.push_back("mean reference speed below the 0.5 m/s §7.2.5.2 suggests");
  p["warnings"] = warnings;
  std::vector<db::ResultRow> out;
  const double deg = core::rad_to_deg(1.0);
  if (is_road(req, Item::Position)) {
    if (!r.run.has_position) throw std::invalid_argument("road test: the logs carry no position to compare");
    const auto& x = r.run.position;
    out.push_back(nav_row(Item::Position, "3d", "deviation_m", r.position_deviation_m, "m", x.budget, 1.0, 0, p));
    out.push_back(nav_row(Item::Position, "h", "horizontal_rms_m", x.horizontal_rms_m, "m", x.horizontal_budget, 1.0, 0, p));
    out.push_back(nav_row(Item::Position, "v", "vertical_rms_m", x.vertical_rms_m, "m", x.vertical_budget, 1.0, 0, p));
  }
  if (is_road(req, Item::Attitude)) {
    if (!r.run.has_attitude) throw std::invalid_argument("road test: the logs carry no attitude to compare");
    const auto& x = r.run.attitude;
    out.push_back(nav_row(Item::Attitude, "3d", "deviation_deg", r.attitude_deviation_rad * deg, "°", x.budget, deg, 0, p));
    out.push_back(nav_row(Item::Attitude, "heading", "rms_deg", x.heading.rms * deg, "°", x.heading.rms_budget, deg, 0, p));
    out.push_back(nav_row(Item::Attitude, "pitch", "rms_deg", x.pitch.rms * deg, "°", x.pitch.rms_budget, deg, 0, p));
    out.push_back(nav_row(Item::Attitude, "roll", "rms_deg", x.roll.rms * deg, "°", x.roll.rms_budget, deg, 0, p));
  }
  return out;
}

std::vector<db::ResultRow> outage_results(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                          const JobRequest& req, const Station& station) {
  const auto runs = simulator_runs(db, job_id, Item::OutageHold);
  const auto& r = runs.front();
  if (!r.params.contains("cut_ns")) throw std::invalid_argument("the outage run's record has no GNSS cut");
  core::OutageOptions oo;
  oo.cut_t = r.params["cut_ns"].get<core::GpsTimeNs>();
  oo.after_s = req.outage_hold.after_s;
  core::OutageHold h;
  try {
    h = core::outage_hold(r.terminal, r.truth, oo, compare_options(station));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("outage_hold: ") + e.what());
  }
  std::vector<db::ResultRow> out;
  for (const auto& pt : h.hold) {
    if (!pt.available)
      throw std::invalid_argument("outage_hold: the record does not reach " + nlohmann::json(pt.after_s).dump() + " s after the cut");
    nlohmann::json p = r.params;
    p["epochs"] = pt.epochs;
    p["rms_3d_m"] = pt.rms_3d_m;
    p["max_3d_m"] = pt.max_3d_m;
    p["error_frame"] = core::to_string(h.error_frame);
    auto add = [&](const char* axis, double v, const core::UncertaintyBudget& b) {
      db::ResultRow row3 = nav_row(Item::OutageHold, axis, "error_m", v, "m", b, 1.0, 0, p);
      row3.after_s = pt.after_s;
      out.push_back(std::move(row3));
    };
    add("3d", pt.error_3d_m, pt.budget);
    add("h", pt.horizontal_m, pt.horizontal_budget);
    add("v", pt.vertical_m, pt.vertical_budget);
  }
  return out;
}

}  // namespace

std::vector<db::ResultRow> simulator_results(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                             const JobRequest& req, const Station& station) {
  std::vector<db::ResultRow> out;
  for (const Item item : {Item::Velocity, Item::Position, Item::Attitude}) {
    if (!runs_on_simulator(req, item)) continue;
    auto more = nav_item_results(db, job_id, item, req, station);
    out.insert(out.end(), more.begin(), more.end());
  }
  if (req.has(Item::OutageHold)) {
    auto more = outage_results(db, job_id, req, station);
    out.insert(out.end(), more.begin(), more.end());
  }
  if (has_road_item(req)) {
    auto more = road_results(db, job_id, req);
    out.insert(out.end(), more.begin(), more.end());
  }
  return out;
}

std::vector<db::ResultRow> analyse_job(const std::shared_ptr<db::Database>& db, std::int64_t job_id,
                                       const JobRequest& req, const Station& station) {
  const db::SampleStore store(db);
  std::vector<db::ResultRow> out;
  if (req.has(Item::Appearance)) {
    out = appearance_results(store.read_events(job_id, "operator"));
    if (out.size() < appearance_checklist().size())
      throw std::invalid_argument("the record holds " + std::to_string(out.size()) + " of the " +
                                  std::to_string(appearance_checklist().size()) + " answers of the appearance checklist");
  }
  {
    auto sim = simulator_results(db, job_id, req, station);
    out.insert(out.end(), sim.begin(), sim.end());
  }
  if (!has_table_item(req)) return out;
  const std::vector<core::TurntableRow> rows = turntable_rows(db, job_id);
  if (rows.empty()) throw std::invalid_argument("the record holds no recorded table step");
  const core::TurntableAnalysis a = core::analyze_turntable(rows, site_of(station), turntable_options_of(station));
  {
    auto table = turntable_results(a, req);
    out.insert(out.end(), table.begin(), table.end());
  }
  if (req.has(Item::BiasStability)) {
    // The static record, read back from the store as recorded (SI, every sample of the step).
    const std::string item(to_string(Item::BiasStability));
    const db::StepRepository steps(db);
    std::vector<core::ImuSample> record;
    for (const auto& s : steps.for_job(job_id))
      if (s.item == item && s.kind == "static") {
        record = store.read_imu(job_id, "terminal.imu", s.t_start_ns, s.t_end_ns);
        break;
      }
    if (record.empty()) throw std::invalid_argument("the record holds no static step for the bias stability");
    auto more = bias_stability_results(record, a, req.bias_stability);
    out.insert(out.end(), more.begin(), more.end());
  }
  return out;
}

}  // namespace navcal::server::jobs
