#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/drivers/formats/json_text.hpp"

#include <cmath>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "navcal/core/units.hpp"

namespace navcal::drivers::formats {

namespace {

using nlohmann::json;

struct Reader {
  std::string source;

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw ScenarioJsonError(source + ": " + path + " " + problem);
  }

  void keys(const json& j, const std::string& path, std::initializer_list<const char*> allowed) const {
    if (!j.is_object()) fail(path, "must be an object");
    for (const auto& [k, _] : j.items()) {
      bool ok = false;
      std::string list;
      for (const char* a : allowed) {
        ok = ok || k == a;
        list += (list.empty() ? "" : ", ") + std::string(a);
      }
      if (!ok) fail(path.empty() ? k : path + "." + k, "is not a known field (expected one of: " + list + ")");
    }
  }

  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "must be a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(path, "must be a finite number");
    return v;
  }

  double required(const json& obj, const char* key, const std::string& path) const {
    if (!obj.contains(key)) fail(path + "." + key, "is missing");
    return number(obj[key], path + "." + key);
  }

  double optional(const json& obj, const char* key, const std::string& path, double fallback = 0.0) const {
    return obj.contains(key) ? number(obj[key], path + "." + key) : fallback;
  }

  double non_negative(const json& obj, const char* key, const std::string& path) const {
    const double v = optional(obj, key, path);
    if (!(v >= 0.0)) fail(path + "." + key, "must be ≥ 0 (a standard deviation or noise density)");
    return v;
  }

  Eigen::Vector3d vec3(const json& obj, const char* key, const std::string& path) const {
    if (!obj.contains(key)) return Eigen::Vector3d::Zero();
    const json& j = obj[key];
    const std::string p = path + "." + key;
    if (!j.is_array() || j.size() != 3) fail(p, "must be an array of 3 numbers (x, y, z)");
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = number(j[static_cast<std::size_t>(i)], p + "[" + std::to_string(i) + "]");
    return v;
  }

  /// Off-diagonal coupling terms {yx, zx, xy, zy, xz, yz} [″] → M_ij [rad].
  Eigen::Matrix3d misalignment(const json& obj, const char* key, const std::string& path) const {
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    if (!obj.contains(key)) return m;
    const std::string p = path + "." + key;
    keys(obj[key], p, {"yx", "zx", "xy", "zy", "xz", "yz"});
    struct Entry { const char* key; int row, col; };
    constexpr Entry entries[] = {{"yx", 1, 0}, {"zx", 2, 0}, {"xy", 0, 1}, {"zy", 2, 1}, {"xz", 0, 2}, {"yz", 1, 2}};
    for (const auto& e : entries)
      if (obj[key].contains(e.key)) m(e.row, e.col) = core::arcsec_to_rad(number(obj[key][e.key], p + "." + e.key));
    return m;
  }
};

json parse(const std::string& text, const std::string& source) {
  try {
    return parse_json_text(text);
  } catch (const JsonTextError& e) {
    throw ScenarioJsonError(source + ": not valid JSON (" + e.what() + ")");
  }
}

}  // namespace

core::Scenario scenario_from_json(const std::string& text, const std::string& source) {
  const Reader r{source};
  const json j = parse(text, source);
  r.keys(j, "", {"start", "initial", "segments"});
  core::Scenario s;
  if (!j.contains("start")) r.fail("start", "is missing (give {\"gps_week\", \"gps_tow_s\"})");
  r.keys(j["start"], "start", {"gps_week", "gps_tow_s"});
  const double week = r.required(j["start"], "gps_week", "start");
  const double tow = r.required(j["start"], "gps_tow_s", "start");
  if (!(week >= 0 && week <= 9999 && week == std::floor(week))) r.fail("start.gps_week", "must be a whole number 0…9999");
  if (!(tow >= 0 && tow < 604800)) r.fail("start.gps_tow_s", "must be within [0, 604800) s");
  s.start = core::gps_time_from_week_tow(static_cast<int>(week), tow);

  if (!j.contains("initial")) r.fail("initial", "is missing");
  const json& in = j["initial"];
  r.keys(in, "initial", {"lat_deg", "lon_deg", "height_m", "speed_mps", "roll_deg", "pitch_deg", "heading_deg"});
  s.initial.lat_rad = core::deg_to_rad(r.required(in, "lat_deg", "initial"));
  s.initial.lon_rad = core::deg_to_rad(r.required(in, "lon_deg", "initial"));
  s.initial.height_m = r.optional(in, "height_m", "initial");
  s.initial.speed_mps = r.optional(in, "speed_mps", "initial");
  s.initial.roll_rad = core::deg_to_rad(r.optional(in, "roll_deg", "initial"));
  s.initial.pitch_rad = core::deg_to_rad(r.optional(in, "pitch_deg", "initial"));
  s.initial.heading_rad = core::deg_to_rad(r.optional(in, "heading_deg", "initial"));

  if (!j.contains("segments") || !j["segments"].is_array()) r.fail("segments", "must be an array of {\"type\", \"duration_s\", \"change\"}");
  std::size_t i = 0;
  for (const json& seg : j["segments"]) {
    const std::string p = "segments[" + std::to_string(i++) + "]";
    r.keys(seg, p, {"type", "duration_s", "change", "turns"});
    if (!seg.contains("type") || !seg["type"].is_string()) r.fail(p + ".type", "must be one of accelerate, roll, pitch, heading");
    const auto type = core::parse_segment_type(seg["type"].get<std::string>());
    if (!type) r.fail(p + ".type", "'" + seg["type"].get<std::string>() + "' is not one of accelerate, roll, pitch, heading");
    core::Segment sg;
    sg.type = *type;
    sg.duration_s = r.required(seg, "duration_s", p);
    double change = r.optional(seg, "change", p);
    if (seg.contains("turns")) {
      if (!seg["turns"].is_number_integer()) r.fail(p + ".turns", "must be a whole number");
      if (sg.type == core::SegmentType::Accelerate) r.fail(p + ".turns", "applies to roll, pitch and heading segments only");
      change += 360.0 * seg["turns"].get<double>();
    }
    sg.change = sg.type == core::SegmentType::Accelerate ? change : core::deg_to_rad(change);
    s.segments.push_back(sg);
  }
  try {
    core::validate(s);
  } catch (const std::invalid_argument& e) {
    throw ScenarioJsonError(source + ": " + e.what());
  }
  return s;
}

core::ImuErrorModel imu_error_model_from_json(const std::string& text, const std::string& source,
                                              std::optional<std::uint64_t>& seed) {
  const Reader r{source};
  const json j = parse(text, source);
  r.keys(j, "", {"seed", "gyro", "accel"});
  core::ImuErrorModel m;
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) r.fail("seed", "must be a non-negative integer");
    seed = j["seed"].get<std::uint64_t>();
  }
  if (j.contains("gyro")) {
    const json& g = j["gyro"];
    r.keys(g, "gyro", {"scale_factor_ppm", "bias_dph", "misalignment_arcsec", "arw_dpsh", "bias_white_dph",
                       "scale_factor_white_ppm", "misalignment_white_arcsec", "bias_instability_dph",
                       "bias_instability_tau_s", "rrw_dphsh"});
    m.gyro.scale_factor_error = r.vec3(g, "scale_factor_ppm", "gyro") * 1e-6;
    m.gyro.bias_radps = r.vec3(g, "bias_dph", "gyro").unaryExpr([](double v) { return core::dph_to_radps(v); });
    m.gyro.misalignment_rad = r.misalignment(g, "misalignment_arcsec", "gyro");
    m.gyro.arw_radpsqrts = core::dpsh_to_radpssqrt(r.non_negative(g, "arw_dpsh", "gyro"));
    m.gyro_noise.bias_white_sigma = core::dph_to_radps(r.non_negative(g, "bias_white_dph", "gyro"));
    m.gyro_noise.scale_factor_white_sigma = core::ppm_to_ratio(r.non_negative(g, "scale_factor_white_ppm", "gyro"));
    m.gyro_noise.misalignment_white_sigma_rad = core::arcsec_to_rad(r.non_negative(g, "misalignment_white_arcsec", "gyro"));
    m.gyro_noise.bias_instability_sigma = core::dph_to_radps(r.non_negative(g, "bias_instability_dph", "gyro"));
    m.gyro_noise.bias_instability_tau_s = r.non_negative(g, "bias_instability_tau_s", "gyro");
    m.gyro_noise.random_walk = core::dph_to_radps(r.non_negative(g, "rrw_dphsh", "gyro")) / 60.0;
  }
  if (j.contains("accel")) {
    const json& a = j["accel"];
    r.keys(a, "accel", {"scale_factor_ppm", "bias_mg", "misalignment_arcsec", "vrw_mpsh", "bias_white_mg",
                        "scale_factor_white_ppm", "misalignment_white_arcsec", "bias_instability_mg",
                        "bias_instability_tau_s", "random_walk_mpssh"});
    constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
    m.accel.scale_factor_error = r.vec3(a, "scale_factor_ppm", "accel") * 1e-6;
    m.accel.bias_mps2 = r.vec3(a, "bias_mg", "accel") * mg;
    m.accel.misalignment_rad = r.misalignment(a, "misalignment_arcsec", "accel");
    m.accel.vrw_mpspsqrts = r.non_negative(a, "vrw_mpsh", "accel") / 60.0;
    m.accel_noise.bias_white_sigma = r.non_negative(a, "bias_white_mg", "accel") * mg;
    m.accel_noise.scale_factor_white_sigma = core::ppm_to_ratio(r.non_negative(a, "scale_factor_white_ppm", "accel"));
    m.accel_noise.misalignment_white_sigma_rad = core::arcsec_to_rad(r.non_negative(a, "misalignment_white_arcsec", "accel"));
    m.accel_noise.bias_instability_sigma = r.non_negative(a, "bias_instability_mg", "accel") * mg;
    m.accel_noise.bias_instability_tau_s = r.non_negative(a, "bias_instability_tau_s", "accel");
    m.accel_noise.random_walk = r.non_negative(a, "random_walk_mpssh", "accel") / 60.0;
  }
  try {
    core::validate(m);
  } catch (const std::invalid_argument& e) {
    throw ScenarioJsonError(source + ": " + e.what());
  }
  return m;
}


std::string imu_error_model_to_json(const core::ImuErrorModel& m) {
  const auto vec = [](const Eigen::Vector3d& v, double scale) { return json::array({v[0] * scale, v[1] * scale, v[2] * scale}); };
  const auto mis = [](const Eigen::Matrix3d& L) {
    const double k = core::rad_to_arcsec(1.0);
    return json{{"yx", L(1, 0) * k}, {"zx", L(2, 0) * k}, {"xy", L(0, 1) * k}, {"zy", L(2, 1) * k}, {"xz", L(0, 2) * k}, {"yz", L(1, 2) * k}};
  };
  constexpr double mg = 1e-3 * core::kStandardGravity_mps2;
  const double dph = core::radps_to_dph(1.0);
  json j;
  j["gyro"] = json{{"scale_factor_ppm", vec(m.gyro.scale_factor_error, 1e6)},
                   {"bias_dph", vec(m.gyro.bias_radps, dph)},
                   {"misalignment_arcsec", mis(m.gyro.misalignment_rad)},
                   {"arw_dpsh", core::radpssqrt_to_dpsh(m.gyro.arw_radpsqrts)},
                   {"bias_white_dph", m.gyro_noise.bias_white_sigma * dph},
                   {"scale_factor_white_ppm", core::ratio_to_ppm(m.gyro_noise.scale_factor_white_sigma)},
                   {"misalignment_white_arcsec", core::rad_to_arcsec(m.gyro_noise.misalignment_white_sigma_rad)},
                   {"bias_instability_dph", m.gyro_noise.bias_instability_sigma * dph},
                   {"bias_instability_tau_s", m.gyro_noise.bias_instability_tau_s},
                   {"rrw_dphsh", m.gyro_noise.random_walk * 60.0 * dph}};
  j["accel"] = json{{"scale_factor_ppm", vec(m.accel.scale_factor_error, 1e6)},
                    {"bias_mg", vec(m.accel.bias_mps2, 1.0 / mg)},
                    {"misalignment_arcsec", mis(m.accel.misalignment_rad)},
                    {"vrw_mpsh", m.accel.vrw_mpspsqrts * 60.0},
                    {"bias_white_mg", m.accel_noise.bias_white_sigma / mg},
                    {"scale_factor_white_ppm", core::ratio_to_ppm(m.accel_noise.scale_factor_white_sigma)},
                    {"misalignment_white_arcsec", core::rad_to_arcsec(m.accel_noise.misalignment_white_sigma_rad)},
                    {"bias_instability_mg", m.accel_noise.bias_instability_sigma / mg},
                    {"bias_instability_tau_s", m.accel_noise.bias_instability_tau_s},
                    {"random_walk_mpssh", m.accel_noise.random_walk * 60.0}};
  return j.dump();
}

}  // namespace navcal::drivers::formats
