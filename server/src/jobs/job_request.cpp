#include "navcal/server/jobs/job_request.hpp"

#include <algorithm>
#include <cmath>
#include <set>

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

}  // namespace

const std::vector<std::string>& known_items() {
  static const std::vector<std::string> items{"appearance", "scale_factor", "bias", "misalignment", "velocity",
                                              "position", "attitude", "outage_hold", "accel", "bias_stability"};
  return items;
}

const std::vector<std::string>& runnable_items() {
  static const std::vector<std::string> items{"scale_factor"};
  return items;
}

int turns_for(double rate_dps, double min_record_s) {
  const double turn_s = 360.0 / std::abs(rate_dps);
  return std::max(1, static_cast<int>(std::ceil(min_record_s / turn_s - 1e-9)));
}

json ScaleFactorParams::to_json() const {
  return {{"rates_dps", rates_dps}, {"orientations", orientations}, {"min_record_s", min_record_s},
          {"settle_s", settle_s}, {"accel_dps2", accel_dps2}};
}

json JobRequest::to_json() const {
  json params = json::object();
  if (std::find(items.begin(), items.end(), "scale_factor") != items.end()) params["scale_factor"] = scale_factor.to_json();
  return {{"station", station}, {"items", items}, {"params", params}};
}

JobRequest parse_job_request(const json& body, const RequestLimits& limits) {
  if (!body.is_object()) bad("", "the request body must be a JSON object");
  reject_unknown_keys(body, "", {"station", "items", "params"});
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
    const auto& known = known_items();
    if (std::find(known.begin(), known.end(), id) == known.end()) {
      std::string list;
      for (auto& k : known) list += (list.empty() ? "" : ", ") + k;
      bad(f, "unknown calibration item '" + id + "' (items: " + list + ")");
    }
    const auto& runnable = runnable_items();
    if (std::find(runnable.begin(), runnable.end(), id) == runnable.end())
      bad(f, "item '" + id + "' cannot be run by this version of navcal yet; runnable: scale_factor");
    if (std::find(r.items.begin(), r.items.end(), id) != r.items.end()) bad(f, "item '" + id + "' is listed twice");
    r.items.push_back(id);
  }

  json params = body.value("params", json::object());
  if (!params.is_object()) bad("/params", "must be an object keyed by item id");
  for (auto it = params.begin(); it != params.end(); ++it) {
    if (std::find(r.items.begin(), r.items.end(), it.key()) == r.items.end())
      bad("/params/" + it.key(), "parameters given for item '" + it.key() + "', which is not in /items");
  }

  if (params.contains("scale_factor")) {
    const json& sf = params["scale_factor"];
    const std::string base = "/params/scale_factor";
    if (!sf.is_object()) bad(base, "must be an object");
    reject_unknown_keys(sf, base, {"rates_dps", "orientations", "min_record_s", "settle_s", "accel_dps2"});
    auto& p = r.scale_factor;
    if (sf.contains("rates_dps")) {
      const json& rates = sf["rates_dps"];
      if (!rates.is_array()) bad(base + "/rates_dps", "must be an array of rates in °/s (± of each is run)");
      if (rates.size() < 2 || rates.size() > 30)
        bad(base + "/rates_dps", "must list 2 to 30 rates (the fit needs at least 4 points with ± of each)");
      p.rates_dps.clear();
      for (std::size_t i = 0; i < rates.size(); ++i) {
        const std::string f = base + "/rates_dps/" + std::to_string(i);
        if (!rates[i].is_number()) bad(f, "must be a number in °/s");
        const double v = rates[i].get<double>();
        if (!std::isfinite(v) || v <= 0) bad(f, "must be a positive rate magnitude in °/s (± of each is run), got " + rates[i].dump());
        if (v < 0.001) bad(f, "must be at least 0.001 °/s (§6.3.1 rate range), got " + rates[i].dump());
        if (v > limits.inner_rate_limit_dps)
          bad(f, "rate " + rates[i].dump() + " °/s exceeds the inner axis' limit of " + json(limits.inner_rate_limit_dps).dump() + " °/s");
        for (double prev : p.rates_dps)
          if (prev == v) bad(f, "rate " + rates[i].dump() + " °/s is listed twice");
        p.rates_dps.push_back(v);
      }
    }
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
  return r;
}

}  // namespace navcal::server::jobs
