#include "navcal/server/jobs/job_request.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <string_view>
#include <tuple>
#include <utility>

#include "navcal/core/orientation.hpp"
#include "navcal/server/jobs/refusal.hpp"

namespace navcal::server::jobs {
namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& field, const std::string& detail) {
  throw Refusal(RefusalKind::Invalid, "Invalid job request", detail, field);
}

void reject_unknown_keys(const json& obj, const std::string& where, const std::set<std::string>& allowed) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (!allowed.count(it.key())) {
      std::string list;
      for (auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      bad(where + "/" + it.key(), "unknown field '" + it.key() + "' (allowed here: " + list + ")");
    }
  }
}

double number_in(const json& v, const std::string& field, double lo, double hi, const std::string& unit) {
  if (!v.is_number()) bad(field, "must be a number in " + unit);
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    bad(field, "must be within " + json(lo).dump() + "…" + json(hi).dump() + " " + unit + ", got " + v.dump());
  }
  return x;
}

std::vector<double> rates_in(const json& rates, const std::string& field, const RequestLimits& limits) {
  if (!rates.is_array()) bad(field, "must be an array of rates in °/s (± of each is run)");
  if (rates.size() < 2 || rates.size() > 30)
    bad(field, "must list 2 to 30 rates (the fit needs at least 4 points with ± of each)");
  std::vector<double> out;
  for (std::size_t i = 0; i < rates.size(); ++i) {
    const std::string f = field + "/" + std::to_string(i);
    if (!rates[i].is_number()) bad(f, "must be a number in °/s");
    const double v = rates[i].get<double>();
    if (!std::isfinite(v) || v <= 0) bad(f, "must be a positive rate magnitude in °/s (± of each is run), got " + rates[i].dump());
    if (v < 0.001) bad(f, "must be at least 0.001 °/s (§6.3.1 rate range), got " + rates[i].dump());
    if (v > limits.inner_rate_limit_dps)
      bad(f, "rate " + rates[i].dump() + " °/s exceeds the inner axis' limit of " + json(limits.inner_rate_limit_dps).dump() + " °/s");
    for (double prev : out)
      if (prev == v) bad(f, "rate " + rates[i].dump() + " °/s is listed twice");
    out.push_back(v);
  }
  return out;
}

std::string orientation_in(const json& o, const std::string& field) {
  if (!o.is_string() || !core::parse_axis_up(o.get<std::string>()))
    bad(field, "must be one of \"+x\", \"-x\", \"+y\", \"-y\", \"+z\", \"-z\"");
  return o.get<std::string>();
}

const json& object_in(const json& params, const std::string& key, const std::set<std::string>& allowed) {
  const json& o = params[key];
  if (!o.is_object()) bad("/params/" + key, "must be an object");
  reject_unknown_keys(o, "/params/" + key, allowed);
  return o;
}

}  // namespace

namespace {
constexpr std::pair<Item, std::string_view> kItemIds[] = {
    {Item::Appearance, "appearance"}, {Item::ScaleFactor, "scale_factor"}, {Item::Bias, "bias"},
    {Item::Misalignment, "misalignment"}, {Item::Velocity, "velocity"}, {Item::Position, "position"},
    {Item::Attitude, "attitude"}, {Item::OutageHold, "outage_hold"}, {Item::Accel, "accel"},
    {Item::BiasStability, "bias_stability"},
};

std::string item_list(const std::vector<Item>& items) {
  std::string list;
  for (auto i : items) list += (list.empty() ? "" : ", ") + std::string(to_string(i));
  return list;
}
}  // namespace

std::string_view to_string(Item item) {
  for (const auto& [i, id] : kItemIds)
    if (i == item) return id;
  return "unknown";
}

std::optional<Item> item_from(std::string_view id) {
  for (const auto& [i, name] : kItemIds)
    if (name == id) return i;
  return std::nullopt;
}

const std::vector<Item>& known_items() {
  static const std::vector<Item> items = [] {
    std::vector<Item> v;
    for (const auto& [i, id] : kItemIds) v.push_back(i);
    return v;
  }();
  return items;
}

const std::vector<Item>& runnable_items() {
  static const std::vector<Item> items{Item::Appearance, Item::ScaleFactor, Item::Bias,     Item::Misalignment,
                                       Item::Velocity,   Item::Position,    Item::Attitude, Item::OutageHold,
                                       Item::Accel,      Item::BiasStability};
  return items;
}

std::string_view to_string(CalibrationKind k) {
  switch (k) {
    case CalibrationKind::First: return "first";
    case CalibrationKind::Subsequent: return "subsequent";
    case CalibrationKind::InUse: return "in_use";
  }
  return "first";
}

const std::vector<Item>& items_of(CalibrationKind k) {
  static const std::vector<Item> first{Item::Appearance, Item::ScaleFactor, Item::Bias,       Item::Misalignment,
                                       Item::Velocity,   Item::Position,    Item::Attitude,   Item::OutageHold,
                                       Item::Accel,      Item::BiasStability};
  static const std::vector<Item> later{Item::Appearance, Item::Velocity, Item::Position, Item::Attitude, Item::OutageHold};
  return k == CalibrationKind::First ? first : later;
}

bool is_simulator_item(Item item) {
  return item == Item::Velocity || item == Item::Position || item == Item::Attitude || item == Item::OutageHold;
}

bool is_road(const JobRequest& req, Item item) {
  if (!req.has(item)) return false;
  if (item == Item::Position) return req.position.method == "road";
  if (item == Item::Attitude) return req.attitude.method == "road";
  return false;
}

bool has_road_item(const JobRequest& req) { return is_road(req, Item::Position) || is_road(req, Item::Attitude); }

bool runs_on_simulator(const JobRequest& req, Item item) {
  return req.has(item) && is_simulator_item(item) && !is_road(req, item);
}

bool has_simulator_run(const JobRequest& req) {
  for (const Item i : {Item::Velocity, Item::Position, Item::Attitude, Item::OutageHold})
    if (runs_on_simulator(req, i)) return true;
  return false;
}

bool has_table_item(const JobRequest& req) {
  for (const Item i : {Item::ScaleFactor, Item::Bias, Item::Misalignment, Item::Accel, Item::BiasStability})
    if (req.has(i)) return true;
  return false;
}

bool attitude_shares_position_runs(const JobRequest& req) {
  return runs_on_simulator(req, Item::Position) && runs_on_simulator(req, Item::Attitude);
}

std::vector<Item> run_order(const JobRequest& req) {
  std::vector<Item> out;
  for (const Item i : {Item::Appearance, Item::ScaleFactor, Item::Misalignment, Item::Bias, Item::Accel,
                       Item::BiasStability, Item::Velocity, Item::Position, Item::Attitude, Item::OutageHold})
    if (req.has(i)) out.push_back(i);
  return out;
}

bool JobRequest::has(Item item) const { return std::find(items.begin(), items.end(), item) != items.end(); }

JobRequest stored_job_request(const std::string& request_json, const RequestLimits& limits) {
  json j = json::parse(request_json);
  if (j.is_object()) j.erase("deviations");  // derived from the rest, not an input
  return parse_job_request(j, limits);
}

int turns_for(double rate_dps, double min_record_s) {
  const double turn_s = 360.0 / std::abs(rate_dps);
  return std::max(1, static_cast<int>(std::ceil(min_record_s / turn_s - 1e-9)));
}

json ScaleFactorParams::to_json() const {
  return {{"rates_dps", rates_dps}, {"orientations", orientations}, {"min_record_s", min_record_s},
          {"settle_s", settle_s}, {"accel_dps2", accel_dps2}};
}

json MisalignmentParams::to_json() const {
  return {{"rates_dps", rates_dps}, {"min_record_s", min_record_s}, {"settle_s", settle_s}, {"accel_dps2", accel_dps2}};
}

json BiasParams::to_json() const {
  return {{"orientation", orientation}, {"first_heading_deg", first_heading_deg}, {"dwell_s", dwell_s}, {"settle_s", settle_s}};
}

json BiasStabilityParams::to_json() const {
  return {{"orientation", orientation}, {"heading_deg", heading_deg}, {"duration_s", duration_s},
          {"settle_s", settle_s}, {"smoothing_s", smoothing_s}};
}

json NavRunParams::to_json() const {
  if (method == "road") return {{"method", method}};
  return {{"method", method}, {"runs", runs}, {"wait_s", wait_s}, {"record_s", record_s}, {"output_rate_hz", output_rate_hz}};
}

json RoadParams::to_json() const {
  return {{"lever_arm_body_m", lever_arm_body_m}, {"lever_arm_enu_m", lever_arm_enu_m}, {"u_position_m", u_position_m},
          {"u_velocity_mps", u_velocity_mps},     {"u_attitude_deg", u_attitude_deg},   {"u_time_tag_s", u_time_tag_s},
          {"u_lever_arm_m", u_lever_arm_m}};
}

json OutageHoldParams::to_json() const {
  return {{"aided_s", aided_s}, {"after_s", after_s}, {"output_rate_hz", output_rate_hz}};
}

json SimulatorParams::to_json() const {
  return {{"grade", grade}, {"speed_mps", speed_mps}, {"imu_from_job", imu_from_job}, {"lever_arm_b_m", lever_arm_b_m}};
}

json AccelParams::to_json() const { return {{"heading_deg", heading_deg}, {"dwell_s", dwell_s}, {"settle_s", settle_s}}; }

std::vector<std::string> JobRequest::deviations() const {
  std::vector<std::string> d;
  auto num = [](double v) { return json(v).dump(); };
  if (has(Item::ScaleFactor)) {
    std::set<int> axes;
    for (const auto& o : scale_factor.orientations) axes.insert(core::vertical_body_axis(*core::parse_axis_up(o)));
    if (axes.size() < 3)
      d.push_back("scale_factor: " + std::to_string(axes.size()) +
                  " of the 3 axes up (§7.2.2 repeats the measurement with X, Y and Z up)");
  }
  if (has(Item::Bias) && bias.dwell_s < 300)
    d.push_back("bias: dwell " + num(bias.dwell_s) + " s per position, shorter than the ≥ 300 s of §7.2.3");
  if (has(Item::Accel) && accel.dwell_s < 300)
    d.push_back("accel: dwell " + num(accel.dwell_s) + " s per position, shorter than navcal's 300 s (as §7.2.3's positions)");
  if (has(Item::BiasStability) && bias_stability.duration_s < 3600)
    d.push_back("bias_stability: a static record of " + num(bias_stability.duration_s) +
                " s, shorter than the ≈ 1 h of §7.2.3");
  const auto runs = [&](Item item, const NavRunParams& p, double spec_record_s) {
    const std::string id(to_string(item));
    if (p.runs < 3) d.push_back(id + ": " + std::to_string(p.runs) + " run(s), fewer than the 3 of the specification");
    if (p.wait_s < 180) d.push_back(id + ": recording starts " + num(p.wait_s) + " s into the run, before the 3 min after lock");
    if (p.record_s < spec_record_s)
      d.push_back(id + ": " + num(p.record_s) + " s recorded per run, shorter than the specification's " + num(spec_record_s) + " s");
  };
  if (has(Item::Velocity)) runs(Item::Velocity, velocity, 900);
  if (runs_on_simulator(*this, Item::Position)) runs(Item::Position, position, 3600);
  if (runs_on_simulator(*this, Item::Attitude) && !attitude_shares_position_runs(*this)) runs(Item::Attitude, attitude, 3600);
  if (has(Item::OutageHold)) {
    if (outage_hold.aided_s < 900)
      d.push_back("outage_hold: the cut after " + num(outage_hold.aided_s) + " s of joint simulation, before the 15 min of §7.2.8");
    const double longest = *std::max_element(outage_hold.after_s.begin(), outage_hold.after_s.end());
    if (longest < 3600) d.push_back("outage_hold: held " + num(longest) + " s after the cut, short of the 3600 s of §7.2.8");
  }
  if (has_simulator_run(*this) && !has_table_item(*this) && simulator.imu_from_job == 0)
    d.push_back("simulator: the IMU error model was not loaded with turntable results (§7.2.5.1 a); the simulated IMU is error-free");
  return d;
}

json JobRequest::to_json() const {
  json params = json::object();
  if (has(Item::ScaleFactor)) params["scale_factor"] = scale_factor.to_json();
  if (has(Item::Misalignment)) params["misalignment"] = misalignment.to_json();
  if (has(Item::Bias)) params["bias"] = bias.to_json();
  if (has(Item::Accel)) params["accel"] = accel.to_json();
  if (has(Item::BiasStability)) params["bias_stability"] = bias_stability.to_json();
  if (has(Item::Velocity)) {
    params["velocity"] = velocity.to_json();
    params["velocity"].erase("method");  // velocity runs on the simulator only
  }
  if (has(Item::Position)) params["position"] = position.to_json();
  if (has(Item::Attitude) && !attitude_shares_position_runs(*this)) params["attitude"] = attitude.to_json();
  if (has(Item::OutageHold)) params["outage_hold"] = outage_hold.to_json();
  if (has_simulator_run(*this)) params["simulator"] = simulator.to_json();
  if (has_road_item(*this)) params["road"] = road.to_json();
  json ids = json::array();
  for (auto i : items) ids.push_back(std::string(to_string(i)));
  json out = {{"station", station}, {"items", ids}, {"params", params}, {"priority", priority}, {"deviations", deviations()}};
  if (kind) out["kind"] = std::string(to_string(*kind));
  if (environment) out["environment"] = {{"temperature_c", environment->temperature_c}, {"humidity_pct", environment->humidity_pct}};
  if (customer > 0) out["customer"] = customer;
  if (terminal > 0) out["terminal"] = terminal;
  return out;
}

namespace {
/// `o[key]`, when present, as three numbers within lo…hi.
void triple_in(const json& o, const std::string& base, const char* key, std::array<double, 3>& out, double lo, double hi,
               const std::string& unit) {
  if (!o.contains(key)) return;
  const json& a = o[key];
  const std::string f = base + "/" + key;
  if (!a.is_array() || a.size() != 3) bad(f, "must be an array of three numbers in " + unit + ", got " + a.dump());
  for (std::size_t i = 0; i < 3; ++i) out[i] = number_in(a[i], f + "/" + std::to_string(i), lo, hi, unit);
}
}  // namespace

JobRequest parse_job_request(const json& body, const RequestLimits& limits) {
  if (!body.is_object()) bad("", "the request body must be a JSON object");
  reject_unknown_keys(body, "", {"station", "kind", "customer", "terminal", "items", "params", "priority", "environment"});
  JobRequest r;

  if (!body.contains("station")) bad("/station", "missing: the id of the station to run on (see GET /api/v1/stations)");
  if (!body["station"].is_string() || body["station"].get<std::string>().empty()) bad("/station", "must be a non-empty string");
  r.station = body["station"].get<std::string>();

  if (body.contains("kind")) {
    const json& k = body["kind"];
    for (const auto kk : {CalibrationKind::First, CalibrationKind::Subsequent, CalibrationKind::InUse})
      if (k.is_string() && k.get<std::string>() == to_string(kk)) r.kind = kk;
    if (!r.kind) bad("/kind", "must be \"first\", \"subsequent\" or \"in_use\" (§7.1), got " + k.dump());
  }
  if (!body.contains("items") && !r.kind)
    bad("/items", "missing: a list of calibration items, e.g. [\"scale_factor\"], or a calibration kind");
  json kind_items = json::array();
  if (r.kind)
    for (const auto i : items_of(*r.kind)) kind_items.push_back(std::string(to_string(i)));
  const json& items = body.contains("items") ? body["items"] : kind_items;
  if (!items.is_array() || items.empty()) bad("/items", "must be a non-empty array of item ids");
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string f = "/items/" + std::to_string(i);
    if (!items[i].is_string()) bad(f, "must be a string item id");
    const auto id = items[i].get<std::string>();
    const auto item = item_from(id);
    if (!item) bad(f, "unknown calibration item '" + id + "' (items: " + item_list(known_items()) + ")");
    const auto& runnable = runnable_items();
    if (std::find(runnable.begin(), runnable.end(), *item) == runnable.end())
      bad(f, "item '" + id + "' cannot be run by this version of navcal yet; runnable: " + item_list(runnable));
    if (r.has(*item)) bad(f, "item '" + id + "' is listed twice");
    if (r.kind) {
      const auto& of = items_of(*r.kind);
      if (std::find(of.begin(), of.end(), *item) == of.end())
        bad(f, "item '" + id + "' is not part of a " + std::string(to_string(*r.kind)) + " calibration (§7.1: " +
                   item_list(of) + ")");
    }
    r.items.push_back(*item);
  }

  for (const auto& [key, target] : {std::pair{"customer", &r.customer}, std::pair{"terminal", &r.terminal}}) {
    if (!body.contains(key)) continue;
    const json& v = body[key];
    if (!v.is_number_integer() || v.get<std::int64_t>() < 1)
      bad(std::string("/") + key, std::string("must be the id of a registered ") + key + " (POST /api/v1/" + key + "s), got " + v.dump());
    *target = v.get<std::int64_t>();
  }

  if (body.contains("priority")) {
    const json& p = body["priority"];
    if (!p.is_number_integer() || p.get<std::int64_t>() < 0 || p.get<std::int64_t>() > 9)
      bad("/priority", "must be a whole number 0…9 (higher runs first), got " + p.dump());
    r.priority = p.get<int>();
  }

  if (body.contains("environment")) {
    const json& e = body["environment"];
    if (!e.is_object()) bad("/environment", "must be an object {\"temperature_c\", \"humidity_pct\"}");
    reject_unknown_keys(e, "/environment", {"temperature_c", "humidity_pct"});
    for (const char* k : {"temperature_c", "humidity_pct"})
      if (!e.contains(k)) bad(std::string("/environment/") + k, "missing: the environment needs both temperature_c and humidity_pct");
    r.environment = EnvironmentEntry{number_in(e["temperature_c"], "/environment/temperature_c", -40, 85, "°C"),
                                     number_in(e["humidity_pct"], "/environment/humidity_pct", 0, 100, "% RH")};
  }

  json params = body.value("params", json::object());
  if (!params.is_object()) bad("/params", "must be an object keyed by item id");
  // The method of position and attitude first: it decides which parameters apply.
  for (const auto& [key, item, p] : {std::tuple{"position", Item::Position, &r.position},
                                     std::tuple{"attitude", Item::Attitude, &r.attitude}}) {
    if (!r.has(item) || !params.contains(key) || !params[key].is_object() || !params[key].contains("method")) continue;
    const json& m = params[key]["method"];
    if (!m.is_string() || (m != "simulator" && m != "road"))
      bad(std::string("/params/") + key + "/method",
          "must be \"simulator\" (§7.2.5.1) or \"road\" (§7.2.5.2: two uploaded logs), got " + m.dump());
    p->method = m.get<std::string>();
  }
  for (auto it = params.begin(); it != params.end(); ++it) {
    if (it.key() == "simulator") {
      if (!has_simulator_run(r)) bad("/params/simulator", "simulator settings given, but /items has no item run on the simulator");
      continue;
    }
    if (it.key() == "road") {
      if (!has_road_item(r))
        bad("/params/road", "road settings given, but no item of /items has /params/<item>/method \"road\"");
      continue;
    }
    const auto item = item_from(it.key());
    if (!item || !r.has(*item))
      bad("/params/" + it.key(), "parameters given for item '" + it.key() + "', which is not in /items");
  }
  if (params.contains("attitude") && attitude_shares_position_runs(r))
    bad("/params/attitude", "attitude shares the position runs when both are in the job: give their parameters under /params/position");
  const auto nav_runs = [&](const char* key, NavRunParams& p) {
    if (!params.contains(key)) return;
    const std::string base = std::string("/params/") + key;
    if (p.method == "road") {
      object_in(params, key, {"method"});  // the road record is the uploaded logs: no runs to set
      return;
    }
    const bool has_method = std::string_view(key) != "velocity";
    const json& o = has_method ? object_in(params, key, {"method", "runs", "wait_s", "record_s", "output_rate_hz"})
                               : object_in(params, key, {"runs", "wait_s", "record_s", "output_rate_hz"});
    if (o.contains("runs")) {
      if (!o["runs"].is_number_integer() || o["runs"].get<std::int64_t>() < 1 || o["runs"].get<std::int64_t>() > 10)
        bad(base + "/runs", "must be a whole number 1…10 (the precision needs at least 2), got " + o["runs"].dump());
      p.runs = o["runs"].get<int>();
    }
    if (o.contains("wait_s")) p.wait_s = number_in(o["wait_s"], base + "/wait_s", 1, 3600, "s");
    if (o.contains("record_s")) p.record_s = number_in(o["record_s"], base + "/record_s", 10, 86400, "s");
    if (o.contains("output_rate_hz")) p.output_rate_hz = number_in(o["output_rate_hz"], base + "/output_rate_hz", 1, 200, "Hz");
  };
  nav_runs("velocity", r.velocity);
  nav_runs("position", r.position);
  nav_runs("attitude", r.attitude);
  if (params.contains("outage_hold")) {
    const std::string base = "/params/outage_hold";
    const json& o = object_in(params, "outage_hold", {"aided_s", "after_s", "output_rate_hz"});
    auto& p = r.outage_hold;
    if (o.contains("aided_s")) p.aided_s = number_in(o["aided_s"], base + "/aided_s", 30, 7200, "s");
    if (o.contains("after_s")) {
      const json& a = o["after_s"];
      if (!a.is_array() || a.empty() || a.size() > 10) bad(base + "/after_s", "must be an array of 1 to 10 hold times in s");
      p.after_s.clear();
      for (std::size_t i = 0; i < a.size(); ++i) {
        const double v = number_in(a[i], base + "/after_s/" + std::to_string(i), 1, 14400, "s");
        if (!p.after_s.empty() && v <= p.after_s.back())
          bad(base + "/after_s/" + std::to_string(i), "hold times must increase, got " + a[i].dump() + " after " + json(p.after_s.back()).dump());
        p.after_s.push_back(v);
      }
    }
    if (o.contains("output_rate_hz")) p.output_rate_hz = number_in(o["output_rate_hz"], base + "/output_rate_hz", 1, 200, "Hz");
  }
  if (params.contains("road")) {
    const std::string base = "/params/road";
    const json& o = object_in(params, "road", {"lever_arm_body_m", "lever_arm_enu_m", "u_position_m", "u_velocity_mps",
                                               "u_attitude_deg", "u_time_tag_s", "u_lever_arm_m"});
    auto& p = r.road;
    const auto triple = [&](const char* k, std::array<double, 3>& out, double lo, double hi, const std::string& unit) {
      triple_in(o, base, k, out, lo, hi, unit);
    };
    triple("lever_arm_body_m", p.lever_arm_body_m, -50, 50, "m");
    triple("lever_arm_enu_m", p.lever_arm_enu_m, -50, 50, "m");
    triple("u_position_m", p.u_position_m, 0, 100, "m");
    triple("u_velocity_mps", p.u_velocity_mps, 0, 10, "m/s");
    triple("u_attitude_deg", p.u_attitude_deg, 0, 10, "°");
    if (o.contains("u_time_tag_s")) p.u_time_tag_s = number_in(o["u_time_tag_s"], base + "/u_time_tag_s", 0, 1, "s");
    if (o.contains("u_lever_arm_m")) p.u_lever_arm_m = number_in(o["u_lever_arm_m"], base + "/u_lever_arm_m", 0, 1, "m");
  }
  if (params.contains("simulator")) {
    const std::string base = "/params/simulator";
    const json& o = object_in(params, "simulator", {"grade", "speed_mps", "imu_from_job", "lever_arm_b_m"});
    auto& p = r.simulator;
    triple_in(o, base, "lever_arm_b_m", p.lever_arm_b_m, -50, 50, "m");
    if (o.contains("grade")) {
      if (!o["grade"].is_string() || (o["grade"] != "dgnss" && o["grade"] != "rtk"))
        bad(base + "/grade", "must be \"dgnss\" or \"rtk\" (§5.6), got " + o["grade"].dump());
      p.grade = o["grade"].get<std::string>();
    }
    if (o.contains("speed_mps")) p.speed_mps = number_in(o["speed_mps"], base + "/speed_mps", 0.5, 100, "m/s");
    if (o.contains("imu_from_job")) {
      if (!o["imu_from_job"].is_number_integer() || o["imu_from_job"].get<std::int64_t>() < 0)
        bad(base + "/imu_from_job", "must be the id of a job with table results (or 0 for this job's), got " + o["imu_from_job"].dump());
      p.imu_from_job = o["imu_from_job"].get<std::int64_t>();
    }
  }

  if (params.contains("scale_factor")) {
    const json& sf = params["scale_factor"];
    const std::string base = "/params/scale_factor";
    if (!sf.is_object()) bad(base, "must be an object");
    reject_unknown_keys(sf, base, {"rates_dps", "orientations", "min_record_s", "settle_s", "accel_dps2"});
    auto& p = r.scale_factor;
    if (sf.contains("rates_dps")) p.rates_dps = rates_in(sf["rates_dps"], base + "/rates_dps", limits);
    if (sf.contains("orientations")) {
      const json& o = sf["orientations"];
      if (!o.is_array() || o.empty()) bad(base + "/orientations", "must be a non-empty array of \"+x\" … \"-z\"");
      p.orientations.clear();
      for (std::size_t i = 0; i < o.size(); ++i) {
        const std::string f = base + "/orientations/" + std::to_string(i);
        if (!o[i].is_string() || !core::parse_axis_up(o[i].get<std::string>()))
          bad(f, "must be one of \"+x\", \"-x\", \"+y\", \"-y\", \"+z\", \"-z\"");
        p.orientations.push_back(o[i].get<std::string>());
      }
    }
    if (sf.contains("min_record_s")) p.min_record_s = number_in(sf["min_record_s"], base + "/min_record_s", 0.1, 36000, "s");
    if (sf.contains("settle_s")) p.settle_s = number_in(sf["settle_s"], base + "/settle_s", 0, 3600, "s");
    if (sf.contains("accel_dps2")) p.accel_dps2 = number_in(sf["accel_dps2"], base + "/accel_dps2", 0.1, 1000, "°/s²");
  }
  if (params.contains("misalignment")) {
    const std::string base = "/params/misalignment";
    const json& m = object_in(params, "misalignment", {"rates_dps", "min_record_s", "settle_s", "accel_dps2"});
    auto& p = r.misalignment;
    if (m.contains("rates_dps")) p.rates_dps = rates_in(m["rates_dps"], base + "/rates_dps", limits);
    if (m.contains("min_record_s")) p.min_record_s = number_in(m["min_record_s"], base + "/min_record_s", 0.1, 36000, "s");
    if (m.contains("settle_s")) p.settle_s = number_in(m["settle_s"], base + "/settle_s", 0, 3600, "s");
    if (m.contains("accel_dps2")) p.accel_dps2 = number_in(m["accel_dps2"], base + "/accel_dps2", 0.1, 1000, "°/s²");
  }
  if (params.contains("bias")) {
    const std::string base = "/params/bias";
    const json& b = object_in(params, "bias", {"orientation", "first_heading_deg", "dwell_s", "settle_s"});
    auto& p = r.bias;
    if (b.contains("orientation")) p.orientation = orientation_in(b["orientation"], base + "/orientation");
    if (b.contains("first_heading_deg"))
      p.first_heading_deg = number_in(b["first_heading_deg"], base + "/first_heading_deg", 0, 360, "°");
    if (b.contains("dwell_s")) p.dwell_s = number_in(b["dwell_s"], base + "/dwell_s", 1, 36000, "s");
    if (b.contains("settle_s")) p.settle_s = number_in(b["settle_s"], base + "/settle_s", 0, 3600, "s");
  }
  if (params.contains("accel")) {
    const std::string base = "/params/accel";
    const json& a = object_in(params, "accel", {"heading_deg", "dwell_s", "settle_s"});
    auto& p = r.accel;
    if (a.contains("heading_deg")) p.heading_deg = number_in(a["heading_deg"], base + "/heading_deg", 0, 360, "°");
    if (a.contains("dwell_s")) p.dwell_s = number_in(a["dwell_s"], base + "/dwell_s", 1, 36000, "s");
    if (a.contains("settle_s")) p.settle_s = number_in(a["settle_s"], base + "/settle_s", 0, 3600, "s");
  }
  if (params.contains("bias_stability")) {
    const std::string base = "/params/bias_stability";
    const json& b =
        object_in(params, "bias_stability", {"orientation", "heading_deg", "duration_s", "settle_s", "smoothing_s"});
    auto& p = r.bias_stability;
    if (b.contains("orientation")) p.orientation = orientation_in(b["orientation"], base + "/orientation");
    if (b.contains("heading_deg")) p.heading_deg = number_in(b["heading_deg"], base + "/heading_deg", 0, 360, "°");
    if (b.contains("settle_s")) p.settle_s = number_in(b["settle_s"], base + "/settle_s", 0, 3600, "s");
    if (b.contains("smoothing_s")) p.smoothing_s = number_in(b["smoothing_s"], base + "/smoothing_s", 0.01, 1000, "s");
    if (b.contains("duration_s")) p.duration_s = number_in(b["duration_s"], base + "/duration_s", 1, 86400, "s");
    if (p.duration_s < 3 * p.smoothing_s)
      bad(base + "/duration_s", "must hold at least three smoothing times (" + json(3 * p.smoothing_s).dump() + " s)");
  }
  return r;
}

}  // namespace navcal::server::jobs
