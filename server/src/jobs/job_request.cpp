#include "navcal/server/jobs/job_request.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "navcal/core/orientation.hpp"
#include "navcal/server/api_error.hpp"

namespace navcal::server::jobs {
namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& field, const std::string& detail) {
  throw ApiError(400, "Invalid job request", detail, field);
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
  static const std::vector<Item> items{Item::Appearance, Item::ScaleFactor, Item::Bias, Item::Misalignment,
                                       Item::Accel, Item::BiasStability};
  return items;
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
  return d;
}

json JobRequest::to_json() const {
  json params = json::object();
  if (has(Item::ScaleFactor)) params["scale_factor"] = scale_factor.to_json();
  if (has(Item::Misalignment)) params["misalignment"] = misalignment.to_json();
  if (has(Item::Bias)) params["bias"] = bias.to_json();
  if (has(Item::Accel)) params["accel"] = accel.to_json();
  if (has(Item::BiasStability)) params["bias_stability"] = bias_stability.to_json();
  json ids = json::array();
  for (auto i : items) ids.push_back(std::string(to_string(i)));
  return {{"station", station}, {"items", ids}, {"params", params}, {"priority", priority}, {"deviations", deviations()}};
}

JobRequest parse_job_request(const json& body, const RequestLimits& limits) {
  if (!body.is_object()) bad("", "the request body must be a JSON object");
  reject_unknown_keys(body, "", {"station", "items", "params", "priority"});
  JobRequest r;

  if (!body.contains("station")) bad("/station", "missing: the id of the station to run on (see GET /api/v1/stations)");
  if (!body["station"].is_string() || body["station"].get<std::string>().empty()) bad("/station", "must be a non-empty string");
  r.station = body["station"].get<std::string>();

  if (!body.contains("items")) bad("/items", "missing: a list of calibration items, e.g. [\"scale_factor\"]");
  const json& items = body["items"];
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
    r.items.push_back(*item);
  }

  if (body.contains("priority")) {
    const json& p = body["priority"];
    if (!p.is_number_integer() || p.get<std::int64_t>() < 0 || p.get<std::int64_t>() > 9)
      bad("/priority", "must be a whole number 0…9 (higher runs first), got " + p.dump());
    r.priority = p.get<int>();
  }

  json params = body.value("params", json::object());
  if (!params.is_object()) bad("/params", "must be an object keyed by item id");
  for (auto it = params.begin(); it != params.end(); ++it) {
    const auto item = item_from(it.key());
    if (!item || !r.has(*item))
      bad("/params/" + it.key(), "parameters given for item '" + it.key() + "', which is not in /items");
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
