// navcal analyze imu|allan|nav|outage|road: the estimators of navcal::core run
// on files, so a lab can re-analyse a record and check the service against
// independent tools. JSON keeps full precision in the contract's units; the
// table view rounds each value to its uncertainty (JJF 1059.1).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <future>
#include <iostream>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli.hpp"
#include "cli_output.hpp"
#include "navcal/core/allan.hpp"
#include "navcal/core/record_compare.hpp"
#include "navcal/core/turntable_analysis.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/csv_columns.hpp"
#include "navcal/drivers/formats/time_tags.hpp"
#include "navcal/drivers/formats/turntable_record.hpp"

namespace navcal::cli {

namespace {

using nlohmann::json;
constexpr const char* kAxes[3] = {"x", "y", "z"};
struct MisName { const char* name; int i, j; };
constexpr MisName kMis[6] = {{"yx", 1, 0}, {"zx", 2, 0}, {"xy", 0, 1}, {"zy", 2, 1}, {"xz", 0, 2}, {"yz", 1, 2}};

json budget_u(const core::UncertaintyBudget& b, double scale) {
  if (b.components().empty()) return {{"U", nullptr}, {"k", nullptr}};
  return {{"U", num(b.expanded_uncertainty() * scale)}, {"k", num(b.coverage_factor())}};
}

json estimate_json(const core::Estimate& e, double scale) {
  return value_u_k(e.value * scale, e.budget.components().empty() ? NAN : e.expanded_uncertainty() * scale,
                   e.budget.components().empty() ? NAN : e.budget.coverage_factor());
}

std::string estimate_text(const core::Estimate& e, double scale) {
  return with_uncertainty(e.value * scale, e.expanded_uncertainty() * scale, e.budget.coverage_factor());
}

// ─────────────────────────────── analyze imu ───────────────────────────────

json accel_json(const core::AccelCalibration& a, const char* method) {
  json j;
  j["method"] = method;
  j["positions"] = a.positions;
  j["g_mps2"] = a.g_mps2;
  for (int i = 0; i < 3; ++i) {
    j["bias_mps2"][kAxes[i]] = estimate_json(a.bias_mps2[i], 1.0);
    const core::Estimate& K = a.scale_factor[i];
    json k = {{"K", num(K.value)}, {"K_error_ppm", num((K.value - 1.0) * 1e6)}};
    const json u = budget_u(K.budget, 1e6);
    k["U_ppm"] = u["U"];
    k["k"] = u["k"];
    j["scale_factor"][kAxes[i]] = k;
  }
  for (const auto& m : kMis) j["misalignment_arcsec"][m.name] = estimate_json(a.misalignment.at(m.i, m.j), core::rad_to_arcsec(1.0));
  return j;
}

void accel_table(Table& t, const core::AccelCalibration& a, const std::string& label) {
  for (int i = 0; i < 3; ++i) t.row({"accel bias " + std::string(kAxes[i]) + label, estimate_text(a.bias_mps2[i], 1.0), "m/s²"});
  for (int i = 0; i < 3; ++i) {
    const core::Estimate& K = a.scale_factor[i];
    t.row({"accel scale factor error " + std::string(kAxes[i]) + label,
           with_uncertainty((K.value - 1.0) * 1e6, K.expanded_uncertainty() * 1e6, K.budget.coverage_factor()), "ppm"});
  }
  for (const auto& m : kMis)
    t.row({"accel misalignment " + std::string(m.name) + label, estimate_text(a.misalignment.at(m.i, m.j), core::rad_to_arcsec(1.0)), "″"});
}

int analyze_imu(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3, {"--input", "--latitude", "--height", "--gravity"}, {"--json"});
  if (!f.count("--input")) throw UsageError("analyze imu needs --input R.csv");
  if (!f.count("--latitude")) throw UsageError("analyze imu needs --latitude DEG (the lab's geodetic latitude)");
  const double lat_deg = parse_double("--latitude", f["--latitude"]);
  if (!(std::abs(lat_deg) <= 90.0)) throw UsageError("--latitude must be within ±90°");
  core::Site site{core::deg_to_rad(lat_deg), f.count("--height") ? parse_double("--height", f["--height"]) : 0.0, std::nullopt};
  if (f.count("--gravity")) site.gravity_mps2 = parse_double("--gravity", f["--gravity"]);

  const std::string path = f["--input"];
  std::vector<core::TurntableRow> rows;
  {
    const std::string text = read_file(path);
    Progress progress("reading " + path, text.size(), 50u << 20);
    drivers::formats::TurntableRecordReadOptions opt;
    opt.progress = [&](std::size_t done, std::size_t) { progress.update(done); };
    try {
      rows = drivers::formats::parse_turntable_record(text, path, opt);
    } catch (const drivers::formats::TurntableRecordError& e) {
      throw InputError(e.what());
    }
    progress.finish();
  }
  if (rows.empty()) throw InputError(path + ": the record has a header but no rows");

  core::TurntableAnalysis a;
  try {
    a = core::analyze_turntable(rows, site);
  } catch (const std::invalid_argument& e) {
    throw InputError(path + ": " + e.what());
  }

  json j;
  j["input"] = path;
  j["rows"] = rows.size();
  j["site"] = {{"latitude_deg", lat_deg}, {"height_m", site.height_m}, {"gravity_mps2", a.gravity.g_mps2},
               {"gravity_measured", a.gravity.measured}};
  json gyro = json::object(), accel = json::object();
  for (int i = 0; i < 3; ++i) {
    if (!a.gyro_scale_factor[i]) continue;
    const core::ScaleFactorResult& r = *a.gyro_scale_factor[i];
    json s = {{"K", r.K}, {"K_error_ppm", r.K_error_ppm}, {"nonlinearity_ppm", num(r.nonlinearity_ppm)},
              {"asymmetry_ppm", num(r.asymmetry_ppm)}};
    const json u = budget_u(r.K_budget, 1e6);
    s["U_ppm"] = u["U"];
    s["k"] = u["k"];
    s["nonlinearity_U_ppm"] = budget_u(r.nonlinearity_budget, 1.0)["U"];
    s["asymmetry_U_ppm"] = std::isfinite(r.asymmetry_ppm) ? budget_u(r.asymmetry_budget, 1.0)["U"] : json(nullptr);
    s["intercept_dph"] = core::radps_to_dph(r.bias_radps);
    s["points"] = r.residuals_radps.size();
    gyro["scale_factor"][kAxes[i]] = s;
  }
  if (a.gyro_bias)
    for (int i = 0; i < 3; ++i) gyro["bias_dph"][kAxes[i]] = estimate_json(a.gyro_bias->bias_radps[i], core::radps_to_dph(1.0));
  if (a.gyro_misalignment)
    for (const auto& m : kMis) gyro["misalignment_arcsec"][m.name] = estimate_json(a.gyro_misalignment->at(m.i, m.j), core::rad_to_arcsec(1.0));
  // The six-position formulas are the specification's; the 12-parameter fit is
  // reported as well, and stands alone when the record lacks one of the six directions.
  if (a.accel_six_position) {
    accel = accel_json(*a.accel_six_position, "six_position");
    if (a.accel_fit) accel["twelve_parameter_fit"] = accel_json(*a.accel_fit, "twelve_parameter_fit");
  } else if (a.accel_fit) {
    accel = accel_json(*a.accel_fit, "twelve_parameter_fit");
  }
  j["gyro"] = gyro;
  j["accel"] = accel;
  json steps = json::array();
  for (const auto& s : a.steps)
    steps.push_back({{"step", s.step}, {"test", std::string(core::to_string(s.test))},
                     {"orientation", std::string(core::to_string(s.orientation))}, {"rows", s.rows},
                     {"samples_used", s.samples_used}, {"turns", s.turns},
                     {"heading_deg", core::rad_to_deg(s.heading_rad)}, {"mean_rate_dps", core::radps_to_dps(s.mean_rate_radps)}});
  j["steps"] = steps;
  j["notes"] = a.notes;
  // What is absent and which steps it needs (turntable_analysis.hpp's presence rules).
  json absent = json::object();
  for (int i = 0; i < 3; ++i)
    if (!a.gyro_scale_factor[i])
      absent[std::string("gyro.scale_factor.") + kAxes[i]] = std::string("needs rate steps with ") + kAxes[i] + " vertical at ≥ 3 distinct rates";
  if (!a.gyro_bias) absent["gyro.bias_dph"] = "needs four_position steps";
  if (!a.gyro_misalignment) absent["gyro.misalignment_arcsec"] = "needs rate steps at ≥ 2 distinct rates for every axis";
  if (!a.accel_six_position && !a.accel_fit) absent["accel"] = "needs six_position steps";
  else if (!a.accel_six_position) absent["accel.six_position"] = "needs six_position steps with each of ±x, ±y, ±z up (the 12-parameter fit is reported)";
  j["absent"] = absent;

  if (f.count("--json")) {
    std::cout << j.dump(2) << std::endl;
    return 0;
  }
  std::cout << path << ": " << rows.size() << " rows, " << a.steps.size() << " steps; latitude " << plain(lat_deg)
            << "°, g = " << plain(a.gravity.g_mps2, 8) << " m/s² (" << (a.gravity.measured ? "measured" : "WGS-84 normal gravity")
            << ")\n\n";
  Table t({"quantity", "value ± U (k)", "unit"});
  for (int i = 0; i < 3; ++i) {
    if (!a.gyro_scale_factor[i]) continue;
    const auto& r = *a.gyro_scale_factor[i];
    const std::string ax = kAxes[i];
    t.row({"gyro K " + ax, with_uncertainty(r.K, r.K_budget.expanded_uncertainty(), r.K_budget.coverage_factor()), "1"});
    t.row({"gyro scale factor error " + ax,
           with_uncertainty(r.K_error_ppm, r.K_budget.expanded_uncertainty() * 1e6, r.K_budget.coverage_factor()), "ppm"});
    t.row({"gyro nonlinearity " + ax,
           with_uncertainty(r.nonlinearity_ppm, r.nonlinearity_budget.expanded_uncertainty(), r.nonlinearity_budget.coverage_factor()), "ppm"});
    if (std::isfinite(r.asymmetry_ppm))
      t.row({"gyro asymmetry " + ax,
             with_uncertainty(r.asymmetry_ppm, r.asymmetry_budget.expanded_uncertainty(), r.asymmetry_budget.coverage_factor()), "ppm"});
  }
  if (a.gyro_bias)
    for (int i = 0; i < 3; ++i)
      t.row({"gyro bias " + std::string(kAxes[i]), estimate_text(a.gyro_bias->bias_radps[i], core::radps_to_dph(1.0)), "°/h"});
  if (a.gyro_misalignment)
    for (const auto& m : kMis)
      t.row({"gyro misalignment " + std::string(m.name), estimate_text(a.gyro_misalignment->at(m.i, m.j), core::rad_to_arcsec(1.0)), "″"});
  if (a.accel_six_position) accel_table(t, *a.accel_six_position, "");
  else if (a.accel_fit) accel_table(t, *a.accel_fit, " (12-parameter fit)");
  if (t.empty()) std::cout << "No result: the record holds none of the steps the analyses need.\n";
  else std::cout << t.str();
  for (const auto& n : a.notes) std::cout << "note: " << n << '\n';
  for (const auto& [item, why] : absent.items()) std::cout << "absent: " << item << " (" << why.get<std::string>() << ")\n";
  return 0;
}

// ─────────────────────────────── analyze allan ───────────────────────────────

/// One numeric column of a CSV record with its time tags.
struct Series {
  std::vector<double> value;
  double first_t = 0, last_t = 0;
  double sample_interval_s = 0;
};

/// One column of a CSV record with its time tags, through the formats library's
/// column reader (the lines parsed on every core).
Series read_column(const std::string& path, const std::string& column, const std::optional<std::string>& step_filter) {
  using drivers::formats::CsvColumnFile;
  try {
    const CsvColumnFile file(path);
    const std::string at_header = path + ": line " + std::to_string(file.header_line()) + ": ";
    const auto c_val = file.column(column);
    if (!c_val) throw InputError(at_header + "the header has no column '" + column + "'");
    const auto c_time = file.column("time_s"), c_week = file.column("gps_week"), c_tow = file.column("gps_tow_s");
    if (!c_time && (!c_week || !c_tow))
      throw InputError(at_header + "the header has no time column (time_s, or gps_week and gps_tow_s)");
    const std::string time_name = c_time ? "time_s" : "gps_tow_s";
    const auto c_step = file.column("step");
    if (step_filter && !c_step) throw InputError(path + ": --step " + *step_filter + " given, but the header has no step column");

    CsvColumnFile::Request q;
    q.numeric = {*c_val};
    if (c_time) q.numeric.push_back(*c_time);
    else q.numeric.insert(q.numeric.end(), {*c_week, *c_tow});
    q.text = c_step;
    q.text_value = step_filter;
    q.threads = std::max(1u, std::thread::hardware_concurrency());
    Progress progress("reading " + path, file.size_bytes(), 50u << 20);
    q.progress = [&](std::size_t done, std::size_t) { progress.update(done); };
    CsvColumnFile::Result r = file.read(q);
    progress.finish();
    file.release_pages();
    if (step_filter && r.rows() == 0) throw InputError(path + ": no rows of step '" + *step_filter + "'");
    if (!step_filter && r.text_values.size() > 1) {
      std::vector<std::string> steps = r.text_values;
      std::sort(steps.begin(), steps.end());
      std::string list;
      for (const auto& st : steps) list += (list.empty() ? "" : ", ") + st;
      throw InputError(path + ": the record holds several steps (" + list + "); choose one with --step NAME");
    }
    Series out;
    out.value = std::move(r.numeric[0]);
    if (out.value.size() < 3) throw InputError(path + ": fewer than 3 samples of '" + column + "'");
    // Time tags: time_s, or weeks relative to the first row's (a double keeps sub-µs resolution).
    std::vector<double> t = std::move(r.numeric[1]);
    if (!c_time) {
      const std::vector<double>& tow = r.numeric[2];
      const double week0 = t.front();
      for (std::size_t i = 0; i < t.size(); ++i) t[i] = (t[i] - week0) * 604800.0 + tow[i];
      r.numeric[2] = {};
    }
    auto line_of = [&](std::size_t row) { return std::to_string(file.line_of_row(q, row)); };
    out.first_t = t.front();
    out.last_t = t.back();
    out.sample_interval_s = (out.last_t - out.first_t) / static_cast<double>(t.size() - 1);
    for (std::size_t i = 1; i < t.size(); ++i) {
      const double d = t[i] - t[i - 1];
      if (!(d > 0))
        throw InputError(path + ": line " + line_of(i) + ", column " + time_name +
                         ": time does not increase (unsorted or duplicated samples)");
      if (std::abs(d - out.sample_interval_s) > 0.5 * out.sample_interval_s)
        throw InputError(path + ": line " + line_of(i) + ", column " + time_name + ": interval " + plain(d) +
                         " s against a mean of " + plain(out.sample_interval_s) +
                         " s — a gap or lost samples; an Allan deviation needs an evenly sampled record");
    }
    return out;
  } catch (const drivers::formats::CsvColumnError& e) {
    throw InputError(e.what());
  }
}

int analyze_allan(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3, {"--input", "--column", "--smoothing-s", "--step", "--spacing", "--confidence"}, {"--json"});
  if (!f.count("--input")) throw UsageError("analyze allan needs --input R.csv");
  if (!f.count("--column")) throw UsageError("analyze allan needs --column NAME (e.g. gyro_z_dps)");
  const double smoothing_s = f.count("--smoothing-s") ? parse_double("--smoothing-s", f["--smoothing-s"]) : 10.0;
  if (!(smoothing_s > 0)) throw UsageError("--smoothing-s must be > 0");
  core::AllanOptions opt;
  if (f.count("--spacing")) {
    const std::string sp = f["--spacing"];
    if (sp == "octave") opt.spacing = core::AllanTauSpacing::Octave;
    else if (sp == "decade") opt.spacing = core::AllanTauSpacing::Decade;
    else if (sp == "all") opt.spacing = core::AllanTauSpacing::All;
    else throw UsageError("--spacing must be octave, decade or all");
  }
  if (f.count("--confidence")) {
    opt.confidence = parse_double("--confidence", f["--confidence"]);
    if (!(opt.confidence > 0 && opt.confidence < 1)) throw UsageError("--confidence must be within (0, 1), e.g. 0.683 or 0.95");
  }
  const std::string column = f["--column"];
  const std::string path = f["--input"];
  const std::optional<std::string> step = f.count("--step") ? std::optional<std::string>(f["--step"]) : std::nullopt;

  // Unit of the column from its name; gyro rate columns get the contract's °/h terms.
  const auto ends = [&](const char* suffix) {
    const std::string sfx = suffix;
    return column.size() >= sfx.size() && column.compare(column.size() - sfx.size(), sfx.size(), sfx) == 0;
  };
  const bool dps = ends("_dps"), radps = ends("_radps");
  const bool gyro = dps || radps;
  const double to_si = dps ? core::dps_to_radps(1.0) : 1.0;  // column unit → core's unit
  std::string unit = dps ? "°/s" : radps ? "rad/s" : ends("_mps2") ? "m/s²" : "column unit";

  Series s = read_column(path, column, step);
  for (double& v : s.value) v *= to_si;
  core::AllanResult ar;
  core::BiasStability bs;
  try {
    ar = core::allan_deviation(s.value, s.sample_interval_s, opt);
    core::BiasStabilityOptions bo;
    bo.smoothing_s = smoothing_s;
    bs = core::bias_stability(s.value, s.sample_interval_s, bo);
  } catch (const std::invalid_argument& e) {
    throw InputError(path + ", column " + column + ": " + e.what());
  }

  json j;
  j["input"] = path;
  j["column"] = column;
  j["unit"] = unit;
  j["samples"] = s.value.size();
  j["sample_interval_s"] = s.sample_interval_s;
  j["confidence"] = ar.confidence;
  json tau = json::array(), adev = json::array(), lo = json::array(), hi = json::array();
  for (const auto& p : ar.points) {
    tau.push_back(p.tau_s);
    adev.push_back(p.adev / to_si);
    lo.push_back(p.adev_low / to_si);
    hi.push_back(p.adev_high / to_si);
  }
  j["tau_s"] = tau;
  j["adev"] = adev;
  j["adev_low"] = lo;
  j["adev_high"] = hi;
  auto term = [](const core::AllanNoiseTerm& t, double scale) { return t.found ? num(t.value * scale) : json(nullptr); };
  if (gyro) {
    j["angle_random_walk_dpsh"] = term(ar.angle_random_walk, core::radpssqrt_to_dpsh(1.0));
    j["bias_instability_dph"] = term(ar.bias_instability, core::radps_to_dph(1.0));
    j["rate_random_walk_dphsh"] = term(ar.rate_random_walk, core::radps_to_dph(1.0) * 60.0);
    if (!ar.bias_instability.found)
      j["bias_instability_upper_bound_dph"] = num(ar.bias_instability.value * core::radps_to_dph(1.0));
    j["bias_stability_dph"] = {{"value", bs.value * core::radps_to_dph(1.0)}, {"smoothing_s", bs.smoothing_s},
                               {"U", num(bs.U * core::radps_to_dph(1.0))}, {"k", num(bs.k)}, {"blocks", bs.blocks}};
    j["bias_dph"] = bs.mean * core::radps_to_dph(1.0);
  } else {
    // Other channels (accelerometers): the same terms in the column's unit.
    j["random_walk"] = term(ar.angle_random_walk, 1.0);            // [unit·√s]
    j["bias_instability"] = term(ar.bias_instability, 1.0);        // [unit]
    j["rate_random_walk"] = term(ar.rate_random_walk, 1.0);        // [unit/√s]
    j["bias_stability"] = {{"value", bs.value}, {"smoothing_s", bs.smoothing_s}, {"U", num(bs.U)}, {"k", num(bs.k)}, {"blocks", bs.blocks}};
  }
  if (f.count("--json")) {
    std::cout << j.dump(2) << std::endl;
    return 0;
  }
  std::cout << path << ", column " << column << ": " << s.value.size() << " samples every " << plain(s.sample_interval_s)
            << " s (" << plain(s.sample_interval_s * static_cast<double>(s.value.size())) << " s)\n\n";
  Table curve({"tau [s]", "adev [" + unit + "]", "low", "high"});
  for (const auto& p : ar.points)
    curve.row({plain(p.tau_s), plain(p.adev / to_si, 5), plain(p.adev_low / to_si, 4), plain(p.adev_high / to_si, 4)});
  std::cout << curve.str() << '\n';
  Table t({"quantity", "value", "unit"});
  auto row_term = [&](const char* name, const core::AllanNoiseTerm& tr, double scale, const std::string& u) {
    t.row({name, tr.found ? plain(tr.value * scale, 4) + " (" + plain(tr.low * scale, 3) + " … " + plain(tr.high * scale, 3) + ")"
                          : "— (no region of the required slope)", u});
  };
  if (gyro) {
    row_term("angle random walk", ar.angle_random_walk, core::radpssqrt_to_dpsh(1.0), "°/√h");
    row_term("bias instability", ar.bias_instability, core::radps_to_dph(1.0), "°/h");
    row_term("rate random walk", ar.rate_random_walk, core::radps_to_dph(1.0) * 60.0, "°/h/√h");
    t.row({"bias stability (" + plain(bs.smoothing_s) + " s)",
           with_uncertainty(bs.value * core::radps_to_dph(1.0), bs.U * core::radps_to_dph(1.0), bs.k), "°/h"});
  } else {
    row_term("random walk", ar.angle_random_walk, 1.0, unit + "·√s");
    row_term("bias instability", ar.bias_instability, 1.0, unit);
    row_term("rate random walk", ar.rate_random_walk, 1.0, unit + "/√s");
    t.row({"bias stability (" + plain(bs.smoothing_s) + " s)", with_uncertainty(bs.value, bs.U, bs.k), unit});
  }
  std::cout << t.str();
  return 0;
}

// ─────────────────────────────── analyze nav / outage / road ───────────────────────────────

struct NavFile {
  std::string path;
  drivers::formats::ParsedRecord record;
  long sbg_week = 0;            ///< the GPS week of an sbgCenter export
  std::string sbg_week_source;  ///< where that came from: "--sbg-week", the other record's path, or "none"
};

NavFile read_nav(const std::string& path, drivers::formats::Format format, const drivers::formats::ReadOptions& opt) {
  NavFile f{path, read_record_file(path, format, opt), opt.sbg_gps_week, "none"};
  if (f.record.nav.empty())
    throw InputError(path + ": no navigation epochs (" + std::string(drivers::formats::to_string(f.record.format)) +
                     " record with " + std::to_string(f.record.imu.size()) + " IMU samples, " +
                     std::to_string(f.record.stats.rejected_total()) + " rejected lines)");
  if (f.record.stats.rejected_total() > 0) {
    std::cerr << "navcal: " << path << ": " << f.record.stats.rejected_total() << " damaged lines rejected";
    if (!f.record.diagnostics.empty()) std::cerr << " (first: " << f.record.diagnostics.front().text() << ")";
    std::cerr << std::endl;
  }
  return f;
}

/// Several records parsed side by side, one thread each (the files are
/// independent); the first failing one, in input order, is reported.
std::vector<NavFile> read_navs(const std::vector<std::pair<std::string, drivers::formats::Format>>& inputs,
                               const drivers::formats::ReadOptions& opt) {
  std::vector<std::future<NavFile>> reads;
  for (const auto& [path, format] : inputs)
    reads.push_back(std::async(std::launch::async, [&opt, path, format] { return read_nav(path, format, opt); }));
  std::vector<NavFile> files;
  for (auto& r : reads) files.push_back(r.get());
  return files;
}

/// "week W TOW S" of a time tag, for messages.
std::string week_tow_text(core::GpsTimeNs t) {
  const auto w = core::week_tow_from_gps_time(t);
  return "week " + std::to_string(w.week) + " TOW " + plain(w.tow_s, 10) + " s";
}

/// An sbgCenter export carries GPS seconds of week without the week (it is read
/// with week 0, or the --sbg-week given). Unless --sbg-week was given, it takes
/// the week of the record it is compared with, when that one carries it: the
/// week that puts the two spans over each other. Refuses when none does.
void take_sbg_week(NavFile& sbg, const NavFile& other, bool week_given) {
  if (sbg.record.format != drivers::formats::Format::Sbg || sbg.sbg_week_source != "none") return;
  if (week_given) {
    sbg.sbg_week_source = "--sbg-week";
    return;
  }
  if (other.record.format == drivers::formats::Format::Sbg || other.record.nav.empty()) return;
  auto& nav = sbg.record.nav;
  const core::GpsTimeNs a = nav.front().t, b = nav.back().t;
  const core::GpsTimeNs c = other.record.nav.front().t, d = other.record.nav.back().t;
  const auto week = drivers::formats::week_overlapping(a, b, c, d);
  if (!week)
    throw InputError(sbg.path + ": an sbgCenter export carries GPS seconds of week without the week (here " + plain(core::seconds_between(0, a), 10) +
                     " … " + plain(core::seconds_between(0, b), 10) + " s), and no GPS week puts them over the span of " + other.path +
                     " (" + week_tow_text(c) + " … " + week_tow_text(d) +
                     "): check that both records are of the same run, or give the week with --sbg-week WEEK");
  const core::GpsTimeNs shift = static_cast<core::GpsTimeNs>(*week) * core::kSecondsPerWeek * core::kNsPerSecond;
  for (auto& e : nav) e.t += shift;
  sbg.sbg_week = *week;
  sbg.sbg_week_source = other.path;
  std::cerr << "navcal: " << sbg.path << ": GPS week " << *week << " taken from " << other.path
            << " (an sbgCenter export has no week; --sbg-week sets it)" << std::endl;
}

json stats_json(const core::AxisStats& s, double scale) {
  const json u = budget_u(s.rms_budget, scale);
  return {{"mean", s.mean * scale}, {"std", s.std * scale}, {"rms", s.rms * scale}, {"rms_U", u["U"]}, {"rms_k", u["k"]}};
}

/// A budget's components, each with its contribution |c|·u in the result's unit
/// (`scale` from SI), for the raw record of a certificate.
json budget_components_json(const core::UncertaintyBudget& b, double scale) {
  json a = json::array();
  for (const auto& c : b.components())
    a.push_back({{"name", c.name}, {"type", c.type == core::UncertaintyType::A ? "A" : "B"},
                 {"contribution", num(c.contribution() * scale)}, {"dof", num(c.degrees_of_freedom)}});
  return a;
}

/// Adds "<key>_U<unit>", "<key>_k" and "<key>_budget" for a budget (nulls without one).
void put_budget(json& j, const std::string& key, const std::string& unit, const core::UncertaintyBudget& b, double scale) {
  const json u = budget_u(b, scale);
  j[key + "_U" + unit] = u["U"];
  j[key + "_k"] = u["k"];
  j[key + "_budget"] = budget_components_json(b, scale);
}

/// "value ± U (k = …)" when there is a budget, else the plain value.
std::string value_text(double value, const core::UncertaintyBudget& b, double scale, int significant = 5) {
  if (b.components().empty()) return plain(value * scale, significant);
  return with_uncertainty(value * scale, b.expanded_uncertainty() * scale, b.coverage_factor());
}

/// One number or three (E,N,U / heading,pitch,roll), each ≥ 0.
Eigen::Vector3d parse_axes_u(const std::string& flag, const std::string& v, double scale) {
  const std::vector<double> x = parse_double_list(flag, v);
  if (x.size() != 1 && x.size() != 3) throw UsageError(flag + " needs one number or three (per axis), got '" + v + "'");
  for (double a : x)
    if (!(a >= 0.0)) throw UsageError(flag + " needs standard uncertainties >= 0, got '" + v + "'");
  if (x.size() == 1) return Eigen::Vector3d::Constant(x[0] * scale);
  return Eigen::Vector3d(x[0], x[1], x[2]) * scale;
}

const std::vector<std::string> kUncertaintyFlags = {"--u-position", "--u-velocity", "--u-attitude-deg",
                                                     "--u-time-tag-s", "--u-lever-arm", "--batches", "--gpfpd-status"};

/// The Type B inputs of the deviation budgets and the batch count from the flags.
void read_uncertainty_flags(Flags& f, core::NavCompareOptions& o) {
  core::NavReferenceUncertainty& u = o.reference_uncertainty;
  if (f.count("--u-position")) u.position_enu_m = parse_axes_u("--u-position", f["--u-position"], 1.0);
  if (f.count("--u-velocity")) u.velocity_enu_mps = parse_axes_u("--u-velocity", f["--u-velocity"], 1.0);
  if (f.count("--u-attitude-deg"))
    u.attitude_rad = parse_axes_u("--u-attitude-deg", f["--u-attitude-deg"], core::deg_to_rad(1.0));
  auto scalar = [&](const char* flag) {
    const double v = parse_double(flag, f[flag]);
    if (!(v >= 0.0)) throw UsageError(std::string(flag) + " needs a standard uncertainty >= 0");
    return v;
  };
  if (f.count("--u-time-tag-s")) u.time_tag_s = scalar("--u-time-tag-s");
  if (f.count("--u-lever-arm")) u.lever_arm_m = scalar("--u-lever-arm");
  if (f.count("--batches")) {
    const double b = parse_double("--batches", f["--batches"]);
    if (!(b >= 2 && b <= 1000 && b == std::floor(b))) throw UsageError("--batches must be a whole number 2…1000");
    o.batches = static_cast<std::size_t>(b);
  }
}

/// The flags a subcommand takes: its own, the uncertainty flags and --gpfpd-status.
std::vector<std::string> with_uncertainty_flags(std::vector<std::string> own) {
  own.insert(own.end(), kUncertaintyFlags.begin(), kUncertaintyFlags.end());
  return own;
}

/// j[key] = {gps_week, from} for an sbgCenter export: the week its time tags
/// were given and where it came from ("--sbg-week", the other record, "none").
void put_sbg_week(json& j, const std::string& key, const NavFile& f) {
  if (f.record.format != drivers::formats::Format::Sbg) return;
  j[key] = {{"gps_week", f.sbg_week}, {"from", f.sbg_week_source}};
}

json run_json(const core::NavRunResult& r, const NavFile& f) {
  json j;
  j["terminal"] = f.path;
  j["format"] = std::string(drivers::formats::to_string(f.record.format));
  j["epochs"] = r.epochs;
  j["rejected_lines"] = f.record.stats.rejected_total();
  put_sbg_week(j, "sbg_week", f);
  j["error_frame"] = core::to_string(r.error_frame);
  j["dropped"] = {{"outside_reference", r.dropped_outside}, {"reference_gap", r.dropped_gap}, {"no_solution", r.dropped_no_solution}};
  const auto a = core::week_tow_from_gps_time(r.first_t), b = core::week_tow_from_gps_time(r.last_t);
  j["span"] = {{"first_gps_week", a.week}, {"first_tow_s", a.tow_s}, {"last_gps_week", b.week}, {"last_tow_s", b.tow_s}};
  if (r.has_position) {
    const auto& p = r.position;
    j["position"] = {{"deviation_m", p.deviation_m}, {"horizontal_rms_m", p.horizontal_rms_m}, {"vertical_rms_m", p.vertical_rms_m},
                     {"horizontal_std_m", p.horizontal_std_m}, {"vertical_std_m", p.vertical_std_m},
                     {"cep50_m", p.cep50_m}, {"r95_m", p.r95_m},
                     {"east", stats_json(p.east, 1)}, {"north", stats_json(p.north, 1)}, {"up", stats_json(p.up, 1)}};
    put_budget(j["position"], "deviation", "_m", p.budget, 1.0);
    for (const auto& [key, budget] : {std::pair<const char*, const core::UncertaintyBudget*>{"horizontal_rms", &p.horizontal_budget},
                                      {"vertical_rms", &p.vertical_budget}}) {
      const json u = budget_u(*budget, 1.0);
      j["position"][std::string(key) + "_U_m"] = u["U"];
      j["position"][std::string(key) + "_k"] = u["k"];
    }
  }
  if (r.has_velocity) {
    const auto& v = r.velocity;
    j["velocity"] = {{"deviation_mps", v.deviation_mps}, {"deviation_literal", v.deviation_literal},
                     {"deviation_literal_flagged", v.literal_flagged},
                     {"east", stats_json(v.east, 1)}, {"north", stats_json(v.north, 1)}, {"up", stats_json(v.up, 1)}};
    put_budget(j["velocity"], "deviation", "_mps", v.budget, 1.0);
  }
  if (r.has_attitude) {
    const auto& t = r.attitude;
    const double d = core::rad_to_deg(1.0);
    j["attitude"] = {{"deviation_deg", t.deviation_rad * d}, {"heading", stats_json(t.heading, d)},
                     {"pitch", stats_json(t.pitch, d)}, {"roll", stats_json(t.roll, d)}};
    put_budget(j["attitude"], "deviation", "_deg", t.budget, d);
  }
  j["time_offset_s"] = r.time_offset.observable ? num(r.time_offset.offset_s) : json(nullptr);
  if (r.time_offset.observable) j["time_offset_u_s"] = num(r.time_offset.u_s);
  j["reference_speed_mean_mps"] = r.reference_speed_mean_mps;
  return j;
}

/// Which ENU frame the figures are in, for a reader.
const char* frame_text(core::ErrorFrame f) {
  return f == core::ErrorFrame::StationCentred ? "the station-centred ENU frame (fixed at the station)"
                                               : "the local-level ENU frame at each epoch's reference position";
}

void run_table(std::ostream& os, const core::NavRunResult& r, const NavFile& f) {
  os << f.path << " (" << drivers::formats::to_string(f.record.format) << "): " << r.epochs << " epochs aligned, "
     << f.record.stats.rejected_total() << " rejected lines";
  if (r.dropped_outside + r.dropped_gap + r.dropped_no_solution > 0)
    os << ", dropped " << r.dropped_outside << " outside / " << r.dropped_gap << " in gaps / " << r.dropped_no_solution << " without solution";
  os << '\n';
  Table t({"quantity", "total", "east|heading", "north|pitch", "up|roll", "unit"});
  auto axis = [](const core::AxisStats& s, double k) { return plain(s.mean * k, 4) + " ± " + plain(s.std * k, 3); };
  if (r.has_position) {
    const auto& p = r.position;
    t.row({"position deviation", value_text(p.deviation_m, p.budget, 1.0), axis(p.east, 1), axis(p.north, 1), axis(p.up, 1), "m"});
    t.row({"horizontal / vertical RMS",
           value_text(p.horizontal_rms_m, p.horizontal_budget, 1.0) + " / " + value_text(p.vertical_rms_m, p.vertical_budget, 1.0),
           "", "", "", "m"});
    t.row({"CEP50 / R95", plain(p.cep50_m, 5) + " / " + plain(p.r95_m, 5), "", "", "", "m"});
  }
  if (r.has_velocity) {
    const auto& v = r.velocity;
    t.row({"velocity deviation", value_text(v.deviation_mps, v.budget, 1.0), axis(v.east, 1), axis(v.north, 1), axis(v.up, 1), "m/s"});
  }
  if (r.has_attitude) {
    const double d = core::rad_to_deg(1.0);
    const auto& a = r.attitude;
    t.row({"attitude deviation", value_text(a.deviation_rad, a.budget, d), axis(a.heading, d), axis(a.pitch, d), axis(a.roll, d), "°"});
  }
  t.row({"time offset", r.time_offset.observable ? plain(r.time_offset.offset_s, 4) + " ± " + plain(r.time_offset.u_s, 2) : "not observable",
         "", "", "", "s"});
  os << t.str() << "(total: value ± U with its coverage factor; per axis: mean ± std of terminal − reference; position east/north/up, "
                    "horizontal and vertical in " << frame_text(r.error_frame) << ")\n";
}

drivers::formats::ReadOptions read_options(Flags& f) {
  drivers::formats::ReadOptions o;
  if (f.count("--sbg-week")) {
    const double w = parse_double("--sbg-week", f["--sbg-week"]);
    if (!(w >= 0 && w <= 9999 && w == std::floor(w))) throw UsageError("--sbg-week must be a GPS week 0…9999");
    o.sbg_gps_week = static_cast<long>(w);
  }
  if (f.count("--leap-seconds")) o.leap_seconds = static_cast<int>(parse_double("--leap-seconds", f["--leap-seconds"]));
  if (f.count("--gpfpd-status")) apply_gpfpd_status_flag("--gpfpd-status", f["--gpfpd-status"], o.gpfpd_status);
  return o;
}

int analyze_nav(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3, with_uncertainty_flags({"--truth", "--terminal", "--format", "--sbg-week", "--leap-seconds"}),
                       {"--json"});
  if (!f.count("--truth")) throw UsageError("analyze nav needs --truth T.csv");
  core::NavCompareOptions co;
  read_uncertainty_flags(f, co);
  const std::vector<std::string> terminals = repeated_flag(argc, argv, 3, "--terminal");
  if (terminals.empty()) throw UsageError("analyze nav needs at least one --terminal FILE");
  const auto format = f.count("--format") ? parse_format_flag("--format", f["--format"]) : drivers::formats::Format::Auto;
  const auto opt = read_options(f);
  const bool week_given = f.count("--sbg-week") > 0;
  std::vector<std::pair<std::string, drivers::formats::Format>> inputs{{f["--truth"], drivers::formats::Format::Auto}};
  for (const auto& path : terminals) inputs.emplace_back(path, format);
  std::vector<NavFile> files = read_navs(inputs, opt);
  NavFile truth = std::move(files.front());
  files.erase(files.begin());
  // An sbgCenter record takes its week from the other side (the truth from the first terminal that has one).
  for (const auto& t : files) take_sbg_week(truth, t, week_given);
  for (auto& t : files) take_sbg_week(t, truth, week_given);
  // All runs at once: the truth is checked and projected once, the runs share the cores.
  std::vector<std::span<const core::NavEpoch>> spans;
  for (const auto& t : files) spans.emplace_back(t.record.nav);
  std::vector<core::NavRunResult> runs;
  try {
    runs = core::compare_runs(spans, truth.record.nav, co);
  } catch (const std::invalid_argument& e) {
    // "run N: …" names the terminal by its place; say its file instead.
    std::string what = e.what();
    std::size_t used = 0;
    if (what.rfind("run ", 0) == 0) {
      const unsigned long k = std::stoul(what.substr(4), &used);
      const std::size_t colon = what.find(": ", 4);
      if (k >= 1 && k <= files.size() && colon != std::string::npos)
        throw InputError(files[k - 1].path + " against " + truth.path + ": " + what.substr(colon + 2));
    }
    throw InputError(truth.path + ": " + what);
  }
  json jruns = json::array();
  for (std::size_t i = 0; i < runs.size(); ++i) jruns.push_back(run_json(runs[i], files[i]));
  json j;
  j["truth"] = truth.path;
  put_sbg_week(j, "truth_sbg_week", truth);
  j["runs"] = jruns;
  std::optional<core::NavPrecision> prec;
  if (runs.size() >= 2) {
    prec = core::precision_across_runs(runs);
    json p = {{"runs", prec->runs}};
    if (prec->has_position) {
      p["position_m"] = prec->position_m, p["horizontal_m"] = prec->horizontal_m, p["vertical_m"] = prec->vertical_m;
      put_budget(p, "position", "_m", prec->position_budget, 1.0);
    }
    if (prec->has_velocity) {
      p["velocity_mps"] = prec->velocity_mps;
      put_budget(p, "velocity", "_mps", prec->velocity_budget, 1.0);
    }
    if (prec->has_attitude) {
      p["attitude_deg"] = core::rad_to_deg(prec->attitude_rad);
      put_budget(p, "attitude", "_deg", prec->attitude_budget, core::rad_to_deg(1.0));
    }
    j["precision"] = p;
  }
  if (f.count("--json")) {
    std::cout << j.dump(2) << std::endl;
    return 0;
  }
  std::cout << "truth " << truth.path << " (" << truth.record.nav.size() << " epochs)\n\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    run_table(std::cout, runs[i], files[i]);
    std::cout << '\n';
  }
  if (prec) {
    Table t({"precision over " + std::to_string(prec->runs) + " runs (ν = " + std::to_string(prec->runs - 1) + ")", "value", "unit"});
    if (prec->has_position) t.row({"position σ_p (2)", value_text(prec->position_m, prec->position_budget, 1.0, 4), "m"});
    if (prec->has_velocity) t.row({"velocity σ_v (8)", value_text(prec->velocity_mps, prec->velocity_budget, 1.0, 4), "m/s"});
    if (prec->has_attitude)
      t.row({"attitude σ_a (5)", value_text(prec->attitude_rad, prec->attitude_budget, core::rad_to_deg(1.0), 4), "°"});
    std::cout << t.str();
  }
  return 0;
}

int analyze_outage(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3,
                       with_uncertainty_flags({"--truth", "--terminal", "--format", "--cut-tow", "--at", "--sbg-week", "--leap-seconds"}),
                       {"--json"});
  if (!f.count("--truth")) throw UsageError("analyze outage needs --truth T.csv");
  core::NavCompareOptions co;
  read_uncertainty_flags(f, co);
  if (!f.count("--terminal")) throw UsageError("analyze outage needs --terminal FILE");
  const auto format = f.count("--format") ? parse_format_flag("--format", f["--format"]) : drivers::formats::Format::Auto;
  core::OutageOptions oo;
  if (f.count("--at")) {
    oo.after_s = parse_double_list("--at", f["--at"]);
    for (double a : oo.after_s)
      if (!(a > 0)) throw UsageError("--at needs hold times > 0 s, e.g. 60,600,3600");
  }
  const auto opt = read_options(f);
  const bool week_given = f.count("--sbg-week") > 0;
  auto both = read_navs({{f["--truth"], drivers::formats::Format::Auto}, {f["--terminal"], format}}, opt);
  NavFile truth = std::move(both[0]);
  NavFile term = std::move(both[1]);
  take_sbg_week(truth, term, week_given);
  take_sbg_week(term, truth, week_given);
  if (f.count("--cut-tow")) {
    const double tow = parse_double("--cut-tow", f["--cut-tow"]);
    if (!(tow >= 0 && tow < 604800)) throw UsageError("--cut-tow must be a GPS time of week within [0, 604800) s");
    // The week of the terminal's record; a cut after a week rollover belongs to the next week.
    const auto first = core::week_tow_from_gps_time(term.record.nav.front().t);
    core::GpsTimeNs t = core::gps_time_from_week_tow(first.week, tow);
    if (tow < first.tow_s - 302400.0) t += core::kSecondsPerWeek * core::kNsPerSecond;
    oo.cut_t = t;
  }
  core::OutageHold h;
  try {
    h = core::outage_hold(term.record.nav, truth.record.nav, oo, co);
  } catch (const std::invalid_argument& e) {
    throw InputError(term.path + " against " + truth.path + ": " + e.what());
  }
  const auto cut = core::week_tow_from_gps_time(h.cut_t);
  json j = {{"truth", truth.path}, {"terminal", term.path}, {"cut_tow_s", cut.tow_s}, {"cut_gps_week", cut.week},
            {"cut_detected", h.cut_detected}, {"rejected_lines", term.record.stats.rejected_total()},
            {"error_frame", core::to_string(h.error_frame)}};
  put_sbg_week(j, "truth_sbg_week", truth);
  put_sbg_week(j, "sbg_week", term);
  json hold = json::array();
  for (const auto& p : h.hold) {
    json e = {{"after_s", p.after_s}, {"available", p.available}, {"epochs", p.epochs}};
    for (const char* k : {"error_3d_m", "horizontal_m", "vertical_m", "rms_3d_m", "max_3d_m"}) e[k] = nullptr;
    if (p.available) {
      e["error_3d_m"] = p.error_3d_m;
      e["horizontal_m"] = p.horizontal_m;
      e["vertical_m"] = p.vertical_m;
      e["rms_3d_m"] = p.rms_3d_m;
      e["max_3d_m"] = p.max_3d_m;
      e["error_enu_m"] = {p.error_enu_m.x(), p.error_enu_m.y(), p.error_enu_m.z()};
      put_budget(e, "error_3d", "_m", p.budget, 1.0);
      put_budget(e, "horizontal", "_m", p.horizontal_budget, 1.0);
      put_budget(e, "vertical", "_m", p.vertical_budget, 1.0);
    }
    hold.push_back(e);
  }
  j["hold"] = hold;
  if (f.count("--json")) {
    std::cout << j.dump(2) << std::endl;
    return 0;
  }
  std::cout << term.path << " against " << truth.path << ": GNSS cut at week " << cut.week << " TOW " << plain(cut.tow_s, 10)
            << " s (" << (h.cut_detected ? "found from the inertial-only status" : "given") << ")\n\n";
  Table t({"after [s]", "3-D error (9) [m]", "horizontal [m]", "vertical [m]", "RMS 3-D [m]", "max 3-D [m]"});
  for (const auto& p : h.hold) {
    if (!p.available) t.row({plain(p.after_s), "— (record does not reach it)", "", "", "", ""});
    else t.row({plain(p.after_s), value_text(p.error_3d_m, p.budget, 1.0), value_text(p.horizontal_m, p.horizontal_budget, 1.0),
                value_text(p.vertical_m, p.vertical_budget, 1.0), plain(p.rms_3d_m, 5), plain(p.max_3d_m, 5)});
  }
  std::cout << t.str() << "(horizontal and vertical in " << frame_text(h.error_frame) << ")\n";
  return 0;
}

int analyze_road(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 3,
                       with_uncertainty_flags({"--reference", "--terminal", "--format", "--reference-format", "--lever-arm",
                                               "--lever-arm-body", "--sbg-week", "--leap-seconds", "--error-frame"}),
                       {"--json"});
  if (!f.count("--reference")) throw UsageError("analyze road needs --reference REF");
  if (!f.count("--terminal")) throw UsageError("analyze road needs --terminal DUT");
  const auto format = f.count("--format") ? parse_format_flag("--format", f["--format"]) : drivers::formats::Format::Auto;
  const auto ref_format = f.count("--reference-format") ? parse_format_flag("--reference-format", f["--reference-format"]) : drivers::formats::Format::Auto;
  core::RoadTestOptions ro;
  read_uncertainty_flags(f, ro.compare);
  if (f.count("--error-frame")) {
    const std::string fr = f["--error-frame"];
    if (fr == "local") ro.compare.error_frame = core::ErrorFrame::LocalLevel;
    else if (fr == "station") ro.compare.error_frame = core::ErrorFrame::StationCentred;
    else throw UsageError("--error-frame must be local (the local level at each reference epoch) or station (fixed at the station)");
  }
  if (f.count("--lever-arm")) {
    const auto l = parse_double_list("--lever-arm", f["--lever-arm"]);
    if (l.size() != 3) throw UsageError("--lever-arm needs three numbers E,N,U in metres, e.g. 0.5,0,1.2");
    ro.compare.lever_arm_enu_m = {l[0], l[1], l[2]};
  }
  if (f.count("--lever-arm-body")) {
    const auto l = parse_double_list("--lever-arm-body", f["--lever-arm-body"]);
    if (l.size() != 3) throw UsageError("--lever-arm-body needs three numbers X,Y,Z in metres (forward, left, up)");
    ro.compare.lever_arm_b_m = {l[0], l[1], l[2]};
  }
  const auto opt = read_options(f);
  const bool week_given = f.count("--sbg-week") > 0;
  auto both = read_navs({{f["--reference"], ref_format}, {f["--terminal"], format}}, opt);
  NavFile ref = std::move(both[0]);
  NavFile dut = std::move(both[1]);
  take_sbg_week(ref, dut, week_given);
  take_sbg_week(dut, ref, week_given);
  core::RoadTestResult r;
  try {
    r = core::road_test(dut.record.nav, ref.record.nav, ro);
  } catch (const std::invalid_argument& e) {
    throw InputError(dut.path + " against " + ref.path + ": " + e.what());
  }
  json j = run_json(r.run, dut);
  j["reference"] = ref.path;
  put_sbg_week(j, "reference_sbg_week", ref);
  j["station"] = {{"lat_deg", core::rad_to_deg(r.station.lat_rad)}, {"lon_deg", core::rad_to_deg(r.station.lon_rad)}, {"height_m", r.station.height_m}};
  j["points"] = r.points;
  if (r.run.has_position) {
    j["position_deviation_m"] = r.position_deviation_m;
    j["position_deviation_U_m"] = budget_u(r.run.position.budget, 1.0)["U"];
  }
  if (r.run.has_attitude) {
    j["attitude_deviation_deg"] = core::rad_to_deg(r.attitude_deviation_rad);
    j["attitude_deviation_U_deg"] = budget_u(r.run.attitude.budget, core::rad_to_deg(1.0))["U"];
  }
  j["mean_speed_mps"] = r.mean_speed_mps;
  j["lever_arm_enu_m"] = {ro.compare.lever_arm_enu_m.x(), ro.compare.lever_arm_enu_m.y(), ro.compare.lever_arm_enu_m.z()};
  j["lever_arm_body_m"] = {ro.compare.lever_arm_b_m.x(), ro.compare.lever_arm_b_m.y(), ro.compare.lever_arm_b_m.z()};
  json warnings = json::array();
  if (r.few_points_warning)
    warnings.push_back("only " + std::to_string(r.points) + " points aligned; the method suggests at least " + std::to_string(ro.suggested_min_points));
  if (r.low_speed_warning)
    warnings.push_back("mean reference speed " + plain(r.mean_speed_mps, 3) + " m/s is below the suggested " + plain(ro.suggested_min_speed_mps) + " m/s");
  j["few_points_warning"] = r.few_points_warning;
  j["low_speed_warning"] = r.low_speed_warning;
  j["warnings"] = warnings;
  for (const auto& w : warnings) std::cerr << "navcal: warning: " << w.get<std::string>() << std::endl;
  if (f.count("--json")) {
    std::cout << j.dump(2) << std::endl;
    return 0;
  }
  std::cout << "road test: " << dut.path << " against " << ref.path << ", station " << plain(core::rad_to_deg(r.station.lat_rad), 10)
            << "°, " << plain(core::rad_to_deg(r.station.lon_rad), 10) << "°, " << plain(r.station.height_m, 7) << " m; "
            << r.points << " points, mean speed " << plain(r.mean_speed_mps, 4) << " m/s\n";
  run_table(std::cout, r.run, dut);
  if (r.run.has_position)
    std::cout << "position deviation (3): " << value_text(r.position_deviation_m, r.run.position.budget, 1.0)
              << " m (a 3-D distance: the same in the station-centred frame of §7.2.5.2 as in any other)\n";
  if (r.run.has_attitude)
    std::cout << "attitude deviation (6): " << value_text(r.attitude_deviation_rad, r.run.attitude.budget, core::rad_to_deg(1.0))
              << " °\n";
  for (const auto& w : warnings) std::cout << "warning: " << w.get<std::string>() << '\n';
  return 0;
}

}  // namespace

int cmd_analyze(int argc, char** argv) {
  const std::string what = argc > 2 ? argv[2] : "";
  if (what == "imu") return analyze_imu(argc, argv);
  if (what == "allan") return analyze_allan(argc, argv);
  if (what == "nav") return analyze_nav(argc, argv);
  if (what == "outage") return analyze_outage(argc, argv);
  if (what == "road") return analyze_road(argc, argv);
  throw UsageError(what.empty() ? "analyze needs imu, allan, nav, outage or road"
                                : "unknown analysis '" + what + "' (use imu, allan, nav, outage or road)");
}

}  // namespace navcal::cli
