#pragma once
// Validation and normalisation of a job request (POST /api/v1/jobs). Pure: no
// I/O, so every refusal is unit-testable. Defaults are filled in, so the stored
// request says exactly what was run.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace navcal::server::jobs {

/// Calibration items of SPEC §7.1 (plus accel and bias_stability).
enum class Item {
  Appearance,
  ScaleFactor,
  Bias,
  Misalignment,
  Velocity,
  Position,
  Attitude,
  OutageHold,
  Accel,
  BiasStability,
};
/// The wire id: "appearance", "scale_factor", "outage_hold", …
std::string_view to_string(Item item);
/// nullopt for an id that is no item.
std::optional<Item> item_from(std::string_view id);

/// Every item, in the order of the specification's table.
const std::vector<Item>& known_items();
/// Items this version can run.
const std::vector<Item>& runnable_items();

/// Parameters of the scale-factor item (SPEC §7.2.2), edge units in the names.
struct ScaleFactorParams {
  std::vector<double> rates_dps{5, 10, 20, 50, 100, 200};  ///< magnitudes; ± of each is run
  std::vector<std::string> orientations{"+x", "+y", "+z"};  ///< body axis up, in turn
  double min_record_s = 10;   ///< at least this long, and a whole number of turns
  double settle_s = 2;        ///< after at-rate, before recording (device time)
  double accel_dps2 = 50;     ///< table acceleration limit for rate changes
  nlohmann::json to_json() const;
};

/// Misalignment (SPEC §7.2.4) when run on its own: rate steps with X, Y and Z
/// up in turn. With scale_factor in the same job over all three axes, its rate
/// steps serve both and none are added.
struct MisalignmentParams {
  std::vector<double> rates_dps{10, 50, 100};  ///< magnitudes; ± of each is run (≥ 2 needed)
  double min_record_s = 10;
  double settle_s = 2;
  double accel_dps2 = 50;
  nlohmann::json to_json() const;
};

/// Zero bias, four-position (SPEC §7.2.3): the body axis `orientation` up
/// (+z: X east, Y north at heading 0), table headings ψ₀, +90°, +180°, +270°.
struct BiasParams {
  std::string orientation = "+z";
  double first_heading_deg = 0;  ///< ψ₀, the table azimuth of the first position
  double dwell_s = 300;          ///< per position, after settling (§7.2.3: ≥ 300 s)
  double settle_s = 10;
  nlohmann::json to_json() const;
};

/// Accelerometers, six-position (±X, ±Y, ±Z up) and the 12-parameter fit.
struct AccelParams {
  double heading_deg = 0;  ///< table azimuth of every position
  double dwell_s = 300;    ///< per position, after settling
  double settle_s = 10;
  nlohmann::json to_json() const;
};

/// Bias stability (SPEC §7.2.3, certificate rows 3–4): one static record, the
/// non-overlapping means over `smoothing_s`, and the Allan deviation with its
/// noise terms.
struct BiasStabilityParams {
  std::string orientation = "+z";
  double heading_deg = 0;
  double duration_s = 3600;  ///< the static record (≈ 1 h)
  double settle_s = 60;      ///< after in-position (thermal and mechanical settling)
  double smoothing_s = 10;   ///< 1, 10 or 100 s
  nlohmann::json to_json() const;
};

/// A run on the GNSS/INS simulator (velocity §7.2.7; position §7.2.5.1 and
/// attitude §7.2.6, which share their runs when both are in a job): `runs`
/// repeated runs, each recorded for `record_s` after waiting `wait_s` from the
/// start of the scenario (the terminal aligns and fixes meanwhile).
struct NavRunParams {
  /// How position and attitude are measured: "simulator" (§7.2.5.1, §7.2.6),
  /// or "road" (§7.2.5.2): a drive logged by the terminal and a reference
  /// system, the two logs uploaded to the job. Velocity runs on the simulator only.
  std::string method = "simulator";
  int runs = 3;
  double wait_s = 180;          ///< §7.2.5.1 f, §7.2.7: 3 min after lock
  double record_s = 3600;       ///< position/attitude 1 h; velocity 15 min
  double output_rate_hz = 10;   ///< the terminal's $GPFPD rate (1…200 Hz)
  nlohmann::json to_json() const;
};

/// Hold after a GNSS outage (§7.2.8): `aided_s` of joint simulation, then,
/// once the terminal reports an aided solution, every signal is cut for the
/// rest of the run; the errors at each of `after_s` after the cut.
struct OutageHoldParams {
  double aided_s = 900;                        ///< 15 min of joint simulation
  std::vector<double> after_s{60, 600, 3600};  ///< hold times after the cut
  double output_rate_hz = 10;                  ///< §7.2.8: 10 Hz
  nlohmann::json to_json() const;
};

/// The road method (§7.2.5.2): the terminal's output point relative to the
/// reference system's, and the reference's stated accuracy (1σ, the Type B
/// inputs of the deviations). The defaults stand for a post-processed
/// reference INS/RTK; give the values of the lab's reference system.
struct RoadParams {
  std::array<double, 3> lever_arm_body_m{0, 0, 0};  ///< reference body frame: x forward, y left, z up
  std::array<double, 3> lever_arm_enu_m{0, 0, 0};   ///< a fixed E, N, U offset
  std::array<double, 3> u_position_m{0.02, 0.02, 0.03};      ///< per ENU axis
  std::array<double, 3> u_velocity_mps{0.01, 0.01, 0.01};    ///< per ENU axis
  std::array<double, 3> u_attitude_deg{0.02, 0.01, 0.01};    ///< heading, pitch, roll
  double u_time_tag_s = 0.001;   ///< alignment of the two logs' time scales
  double u_lever_arm_m = 0.005;  ///< each measured lever-arm component
  nlohmann::json to_json() const;
};

/// Settings every simulator item of a job shares.
struct SimulatorParams {
  std::string grade = "dgnss";      ///< the GNSS solution the signal supports: "dgnss" or "rtk" (§5.6)
  double speed_mps = 10;            ///< cruise speed of navcal's default dynamic scenario
  /// A job whose table results feed the simulator's IMU error model (§7.2.5.1 a);
  /// 0: this job's own table items (they run first).
  std::int64_t imu_from_job = 0;
  /// The GNSS antenna's phase centre from the terminal's IMU, body frame (x
  /// forward, y left, z up) [m]: the simulator makes its fixes there. The
  /// terminal is installed with the same arm (its own configuration).
  std::array<double, 3> lever_arm_b_m{0, 0, 0};
  nlohmann::json to_json() const;
};

/// The kind of calibration (§7.1 table): which items it has.
enum class CalibrationKind { First, Subsequent, InUse };
/// "first", "subsequent", "in_use".
std::string_view to_string(CalibrationKind k);
/// The items of a kind, in the specification's order: a first calibration has
/// every item (with accel and bias_stability), a subsequent or in-use one the
/// checklist and the simulator items.
const std::vector<Item>& items_of(CalibrationKind k);

/// The environment as entered with the request, for a station without a
/// sensor (SPEC §6.1); edge units in the names.
struct EnvironmentEntry {
  double temperature_c = 0;
  double humidity_pct = 0;
};

struct JobRequest {
  std::string station;
  /// The kind of calibration; absent for a job of single items.
  std::optional<CalibrationKind> kind;
  /// The registered customer and terminal (ids; 0 when not given). Their
  /// existence is checked by the caller.
  std::int64_t customer = 0;
  std::int64_t terminal = 0;
  std::vector<Item> items;
  /// 0…9, higher first; equal priorities run first come first served.
  int priority = 0;
  ScaleFactorParams scale_factor;
  MisalignmentParams misalignment;
  BiasParams bias;
  AccelParams accel;
  BiasStabilityParams bias_stability;
  NavRunParams velocity{"simulator", 3, 180, 900, 200};
  NavRunParams position;
  NavRunParams attitude;
  OutageHoldParams outage_hold;
  SimulatorParams simulator;
  RoadParams road;
  std::optional<EnvironmentEntry> environment;
  nlohmann::json to_json() const;   ///< normalised, defaults filled
  /// What the request shortens or leaves out against the specification, in
  /// words, for the job and its certificate (empty when it follows it).
  std::vector<std::string> deviations() const;
  bool has(Item item) const;
};

/// Whether the item is one of the navigation items (velocity, position,
/// attitude, outage_hold), measured on the simulator or on the road.
bool is_simulator_item(Item item);
/// Whether the job measures the item on the road (position, attitude with
/// method "road"): from the two uploaded logs, not from simulator runs.
bool is_road(const JobRequest& req, Item item);
/// Whether the job has an item measured on the road.
bool has_road_item(const JobRequest& req);
/// Whether the job runs the item on the simulator.
bool runs_on_simulator(const JobRequest& req, Item item);
/// Whether the job has an item run on the simulator.
bool has_simulator_run(const JobRequest& req);
/// Whether the request has an item measured on the rate table.
bool has_table_item(const JobRequest& req);
/// Attitude has no runs of its own when the job measures position on the
/// simulator too: its runs (position's parameters) give both.
bool attitude_shares_position_runs(const JobRequest& req);
/// The items in the order a station runs them: the checklist, the table items
/// (their results feed the simulator's IMU model), then the simulator items.
std::vector<Item> run_order(const JobRequest& req);

/// Limits the request is checked against (from the station).
struct RequestLimits {
  double inner_rate_limit_dps = 400;
};

/// Throws Refusal (Invalid) naming the field as a JSON pointer for anything wrong
/// (types, unknown keys, ranges); the station's existence is checked by the caller.
JobRequest parse_job_request(const nlohmann::json& body, const RequestLimits& limits);

/// The request of a stored job (JobRequest::to_json's text) read back.
JobRequest stored_job_request(const std::string& request_json, const RequestLimits& limits);

/// Whole turns recorded at `rate_dps` so that the record lasts ≥ min_record_s.
int turns_for(double rate_dps, double min_record_s);

}  // namespace navcal::server::jobs
