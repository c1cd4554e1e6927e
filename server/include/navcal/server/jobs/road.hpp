#pragma once
// The road method of position and attitude (SPEC §7.2.5.2, §7.2.6 road): the
// terminal and a reference system are driven together and each logs its
// solution; the two logs are uploaded to the job (POST
// /api/v1/jobs/{id}/uploads/{reference|terminal}). Each upload is parsed with
// the format detected (or named), stored as a navigation stream of the job's
// record (`road.reference`, `road.terminal`) and described on the `uploads`
// event stream (size, SHA-256 of the bytes as received, format, epochs,
// rejected lines). The job's road phase waits, as `awaiting_operator`, until
// both are there; the results come from the stored streams through
// core::road_test, the entry point of `navcal analyze road`.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/drivers/formats/record_reader.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/phases.hpp"

namespace navcal::server::jobs {

/// The two logs of a road test.
enum class RoadLog { Reference, Terminal };
/// "reference", "terminal".
std::string_view to_string(RoadLog log);
std::optional<RoadLog> road_log_from(std::string_view id);
/// The stream of the record that holds the log: "road.reference", "road.terminal".
std::string road_stream(RoadLog log);

/// One log as received and parsed.
struct RoadUpload {
  RoadLog log = RoadLog::Terminal;
  std::size_t bytes = 0;
  std::string sha256;  ///< of the bytes as received (hex)
  drivers::formats::Format format = drivers::formats::Format::Auto;
  std::vector<core::NavEpoch> epochs;
  std::size_t rejected_lines = 0;
  std::string first_rejection;  ///< "line 12: …" (empty when none)
  std::optional<long> sbg_week;  ///< the GPS week given to an sbgCenter export
  std::string sbg_week_from;     ///< "gps_week" (asked for) or "the other log"
};

/// Parses a log. `format` Auto detects it. An sbgCenter export carries GPS
/// seconds of week only: its week is `gps_week` when given, else the week
/// that puts it over `other` (the other log, when uploaded already). Throws
/// std::invalid_argument naming what is wrong: an unreadable log, one without
/// navigation epochs, an sbgCenter export whose week cannot be found.
RoadUpload parse_road_upload(RoadLog log, std::string_view body, drivers::formats::Format format,
                             std::optional<long> gps_week, const std::vector<core::NavEpoch>* other);

/// The road phase: waits (awaiting_operator) until both logs are on the
/// record, then tags the terminal log's span as a `road_log` step.
void run_road(ProcedureContext& ctx, const JobRequest& req, Item item, const PhaseProgress& progress);

}  // namespace navcal::server::jobs
