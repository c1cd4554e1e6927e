#include "navcal/server/jobs/road.hpp"
#include "../common/sha256_hex.hpp"

#include <sodium.h>

#include <algorithm>
#include <array>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "navcal/core/time.hpp"
#include "navcal/drivers/formats/time_tags.hpp"

namespace navcal::server::jobs {
namespace {
using nlohmann::json;

using detail::sha256_hex;

/// An sbgCenter export read with week 0 has time tags within the first week.
bool lacks_week(const std::vector<core::NavEpoch>& nav) {
  return !nav.empty() && nav.back().t < core::kSecondsPerWeek * core::kNsPerSecond;
}
}  // namespace

std::string_view to_string(RoadLog log) { return log == RoadLog::Reference ? "reference" : "terminal"; }

std::optional<RoadLog> road_log_from(std::string_view id) {
  if (id == "reference") return RoadLog::Reference;
  if (id == "terminal") return RoadLog::Terminal;
  return std::nullopt;
}

std::string road_stream(RoadLog log) { return "road." + std::string(to_string(log)); }

RoadUpload parse_road_upload(RoadLog log, std::string_view body, drivers::formats::Format format,
                             std::optional<long> gps_week, const std::vector<core::NavEpoch>* other) {
  RoadUpload u;
  u.log = log;
  u.bytes = body.size();
  u.sha256 = sha256_hex(body);
  const std::string what = "the " + std::string(to_string(log)) + " log";
  if (body.empty()) throw std::invalid_argument(what + " is empty: send the raw log as the request body");
  drivers::formats::ReadOptions opt;
  if (gps_week) opt.sbg_gps_week = *gps_week;
  drivers::formats::RecordReader reader(format, opt);
  reader.expect_lines(body.size() / 64 + 16);
  constexpr std::size_t kChunk = 4u << 20;
  for (std::size_t at = 0; at < body.size(); at += kChunk) reader.push(body.substr(at, kChunk));
  drivers::formats::ParsedRecord r = reader.finish();
  if (!r.ok()) throw std::invalid_argument(what + ": " + r.error);
  u.format = r.format;
  u.rejected_lines = r.stats.rejected_total();
  if (!r.diagnostics.empty()) u.first_rejection = r.diagnostics.front().text();
  if (r.nav.empty())
    throw std::invalid_argument(what + " holds no navigation epochs (read as " + std::string(drivers::formats::to_string(r.format)) +
                                ": " + std::to_string(r.imu.size()) + " IMU samples, " + std::to_string(u.rejected_lines) +
                                " rejected lines" + (u.first_rejection.empty() ? "" : ", the first: " + u.first_rejection) +
                                "); the road method needs a position or attitude solution per epoch");
  u.epochs = std::move(r.nav);
  if (u.format == drivers::formats::Format::Sbg) {
    if (gps_week) {
      u.sbg_week = *gps_week;
      u.sbg_week_from = "gps_week";
    } else if (lacks_week(u.epochs)) {
      // The week is the one that puts this log over the other (as `navcal analyze road` does).
      if (!other || other->empty() || lacks_week(*other))
        throw std::invalid_argument(what + " is an sbgCenter export, which carries GPS seconds of week without the week: "
                                           "upload the other log first (its week is then taken), or give ?gps_week=WEEK");
      const auto week = drivers::formats::week_overlapping(u.epochs.front().t, u.epochs.back().t, other->front().t, other->back().t);
      if (!week)
        throw std::invalid_argument(what + " is an sbgCenter export without the GPS week, and no week puts its span over the "
                                           "other log's: check that both logs are of the same drive, or give ?gps_week=WEEK");
      const core::GpsTimeNs shift = static_cast<core::GpsTimeNs>(*week) * core::kSecondsPerWeek * core::kNsPerSecond;
      for (auto& e : u.epochs) e.t += shift;
      u.sbg_week = *week;
      u.sbg_week_from = "the other log";
    }
  }
  return u;
}

void run_road(ProcedureContext& ctx, const JobRequest& req, Item item, const PhaseProgress& progress) {
  // Position and attitude on the road share one drive, so one pair of logs and one step.
  if (item == Item::Attitude && is_road(req, Item::Position)) return;
  if (ctx.skip_done_step()) {
    progress(1.0, "the road logs were on the record before the interruption");
    return;
  }
  const auto have = [&](RoadLog l) { return ctx.store.count(ctx.job_id, road_stream(l)) > 0; };
  const auto missing = [&] {
    std::string m;
    for (const RoadLog l : {RoadLog::Reference, RoadLog::Terminal})
      if (!have(l)) m += std::string(m.empty() ? "" : " and ") + "the " + std::string(to_string(l)) + " log";
    return m;
  };
  if (!have(RoadLog::Reference) || !have(RoadLog::Terminal)) {
    progress(0.0, "waiting for the road logs");
    ctx.await_operator("upload " + missing() + " of the road test (POST /api/v1/jobs/" + std::to_string(ctx.job_id) +
                           "/uploads/reference and …/uploads/terminal)",
                       [&] { return have(RoadLog::Reference) && have(RoadLog::Terminal); });
  }
  const auto terminal = ctx.store.read_nav(ctx.job_id, road_stream(RoadLog::Terminal), INT64_MIN, INT64_MAX);
  json uploads = json::array();
  for (const auto& e : ctx.store.read_events(ctx.job_id, "uploads")) uploads.push_back(json::parse(e.json));
  const json params = {{"method", "road"}, {"uploads", uploads}, {"road", req.road.to_json()}};
  tag_record_step(ctx, item, "road_log", "", 0.0, 0.0, terminal.front().t, terminal.back().t, params.dump());
  progress(1.0, "road logs on the record: " + std::to_string(terminal.size()) + " terminal epochs");
}

}  // namespace navcal::server::jobs
