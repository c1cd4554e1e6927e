#pragma once
// The registered procedures: one per item, each with the station's devices it
// drives, its planned device time and its acquisition. The runner walks the
// job's items through this table (no per-item code of its own), and a job is
// checked against its station's devices when it is created, not hours into
// its run when an item first reaches for a device the station lacks.
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "navcal/core/imu_synthesis.hpp"
#include "navcal/server/jobs/job_request.hpp"
#include "navcal/server/jobs/phases.hpp"
#include "navcal/server/jobs/procedure.hpp"
#include "navcal/server/jobs/station.hpp"

namespace navcal::server::jobs {

/// A device of a station that a procedure drives. (A fixture is not one: a
/// station without one has the operator re-mount the terminal when asked.)
enum class Device { Turntable, TerminalStream, TerminalControl, Simulator };
/// "turntable", "terminal stream", "terminal control link", "simulator".
std::string_view to_string(Device d);
/// Whether the station has the device (a factory for it).
bool station_has(const Station& station, Device d);

/// The simulator's IMU error model for the job (§7.2.5.1 a), computed on
/// first use from the table results (this job's or the named job's).
using SimulatorImu = std::function<const core::ImuErrorModel&()>;

struct Procedure {
  Item item;
  /// The devices the item drives under this request; none for the checklist
  /// (a person answers) and for the road method (its logs are uploaded).
  std::vector<Device> (*needs)(const JobRequest& req);
  /// Planned device time [s], for progress and the ETA.
  double (*planned_s)(const JobRequest& req);
  /// The acquisition: drives the devices, records, tags its steps.
  void (*run)(ProcedureContext& ctx, const JobRequest& req, const SimulatorImu& imu, const PhaseProgress& progress);
};

/// The procedure of an item; every Item has one.
const Procedure& procedure_of(Item item);

/// An item of the request that the station cannot run, with what it lacks.
struct MissingDevices {
  Item item;
  std::vector<Device> devices;
};
/// The request's items whose devices the station lacks, in run order; empty
/// when the station can run the whole job.
std::vector<MissingDevices> missing_devices(const Station& station, const JobRequest& req);

}  // namespace navcal::server::jobs
