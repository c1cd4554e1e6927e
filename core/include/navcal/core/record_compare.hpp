#pragma once
// Comparing a terminal's navigation record with a truth / reference record
// (§7.2.5 f, Appendix D): time alignment, lever arm, ENU errors, and the draft's
// navigation accuracy formulas (1)–(9) as navcal reads them (SPEC.md, "Errors in
// the draft"): per run (1)/(3) position deviation, (4)/(6) attitude deviation,
// (7) velocity deviation with the 1/n the draft omits (the literal value is kept
// and flagged); across runs the precision (2), (5), (8); after a GNSS cut the
// hold error (9).
//
// Conventions.
//  - Errors are terminal − reference, SI and radians: metres in ENU, m/s in ENU,
//    attitude (heading, pitch, roll) differences wrapped to [−π, π). By default
//    (ErrorFrame::LocalLevel) each epoch's position error is taken in the
//    local-level ENU frame at the reference position of that epoch, so that "up"
//    is the local vertical however far the record runs; a frame fixed at a far
//    origin tilts by distance/R (8 mrad after 50 km) and shows horizontal error
//    as vertical. ErrorFrame::StationCentred keeps the frame of the origin.
//    The 3-D figures (1), (3), (9) are the same in either frame (a rotation
//    keeps the norm); the east/north/up and horizontal/vertical splits are not.
//  - Both records are on one time scale (GPST, NavEpoch::t). A terminal time tag
//    t becomes t + terminal_time_offset_s before alignment ("terminal time +
//    offset = reference time"); TimeOffsetEstimate uses the same sign, so its
//    offset_s can be fed back as terminal_time_offset_s.
//  - Attitude angles per nav_epoch.hpp / frames.hpp (heading from true north
//    toward east, pitch nose up, roll right side down, applied heading → pitch →
//    roll). The lever arm is expressed in the REFERENCE's body frame with
//    navcal's body axes (frames.hpp): x forward (the heading direction), y left,
//    z up. It is the position of the terminal's output point relative to the
//    reference's output point: the reference position moved by
//    C_b^n(reference attitude)·l_b is compared with the terminal's. (A lever arm
//    measured in forward-right-down axes is (x, −y, −z) here.)
//  - The reference is interpolated to the terminal's epochs and never
//    extrapolated: position linearly in ENU, velocity linearly, attitude on
//    unwrapped angles or by quaternion slerp.
//
// No I/O. Every error is std::invalid_argument naming the record, the epoch index
// and what to do.
#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/core/time.hpp"
#include "navcal/core/uncertainty.hpp"

namespace navcal::core {

/// Origin of a local ENU frame (WGS-84 geodetic).
struct EnuOrigin {
  double lat_rad = 0.0;   ///< −π/2 … π/2
  double lon_rad = 0.0;   ///< any (wrapped)
  double height_m = 0.0;  ///< ellipsoidal height
};

/// Geodetic → local ENU with a fixed origin: the transformation of
/// GeographicLib::LocalCartesian (WGS-84; the origin's ECEF position and rotation
/// are taken from it), evaluated with a fast path for records: the sines and
/// cosines of a point are obtained from those of a nearby anchor point by exact
/// angle addition (Taylor series of the small difference, truncation < 1e-25),
/// so a record costs about one trigonometric evaluation per several kilometres.
/// Agrees with LocalCartesian::Forward to < 1e-8 m (tested).
class LocalEnuProjection {
 public:
  /// Throws std::invalid_argument for a non-finite origin or |lat| > π/2.
  explicit LocalEnuProjection(const EnuOrigin& origin);

  /// Cached trigonometry of the last exactly evaluated point.
  struct Anchor {
    bool valid = false;
    double lat = 0.0, lon = 0.0, sin_lat = 0.0, cos_lat = 1.0, sin_lon = 0.0, cos_lon = 1.0;
    double w = 1.0;                 ///< 1 − e²·sin²(lat)
    double prime_vertical_m = 0.0;  ///< N(lat) = a/√w
  };

  /// ENU [m] of a geodetic point; `anchor` is read and updated (pass one Anchor
  /// per sequence of nearby points; a default Anchor works for any point).
  Eigen::Vector3d forward(double lat_rad, double lon_rad, double height_m, Anchor& anchor) const;
  Eigen::Vector3d forward(double lat_rad, double lon_rad, double height_m) const;
  /// The ECEF position [m] of the same computation (forward = R_ecef_enu·(ecef − origin)).
  Eigen::Vector3d ecef_m(double lat_rad, double lon_rad, double height_m, Anchor& anchor) const;
  /// Rotation ECEF → ENU at the origin (rows: east, north, up).
  const Eigen::Matrix3d& R_ecef_enu() const { return R_ecef_enu_; }
  /// Rotation ECEF → the local-level ENU frame at (lat, lon) (rows: east, north,
  /// up there), with the trigonometry of forward(); `anchor` as for forward().
  Eigen::Matrix3d R_ecef_enu_at(double lat_rad, double lon_rad, Anchor& anchor) const;

  const EnuOrigin& origin() const { return origin_; }

 private:
  /// sin/cos of (lat, lon) from the anchor's by angle addition (or exactly, re-anchoring).
  void trig(double lat_rad, double lon_rad, Anchor& anchor, double& sp, double& cp, double& sl, double& cl) const;

  EnuOrigin origin_;
  double a_m_ = 0.0;  ///< WGS-84 semi-major axis (GeographicLib)
  double e2_ = 0.0;   ///< first eccentricity squared
  Eigen::Vector3d origin_ecef_m_;
  Eigen::Matrix3d R_ecef_enu_;  ///< rows: east, north, up unit vectors in ECEF
};

/// How the reference attitude is interpolated between its epochs.
enum class AttitudeInterpolation {
  UnwrappedAngles,  ///< heading and roll on the shorter arc, pitch linearly (default; cheap)
  Slerp,            ///< quaternion slerp of the body attitude, Euler angles taken afterwards
};

/// The ENU frame the position errors are resolved in (their 3-D size is the same
/// in both).
enum class ErrorFrame {
  LocalLevel,      ///< at the reference position of each epoch: up is the local vertical (default)
  StationCentred,  ///< fixed at the origin (NavCompareOptions::origin; the road test's station)
};

/// "local_level", "station_centred".
const char* to_string(ErrorFrame f);

/// What happens to terminal epochs outside the reference's time span.
enum class ReferenceSpan {
  RequireCover,  ///< the reference must cover the terminal's whole span, else throw (default)
  DropOutside,   ///< drop (and count) terminal epochs outside it; throw if none is left
};

/// Standard uncertainties (1σ) of what a comparison takes as known: the Type B
/// inputs of the deviation budgets. All zero by default (a computed truth, exact
/// time tags, no lever arm).
struct NavReferenceUncertainty {
  /// The reference's own position error per ENU axis [m] (a simulator's stated
  /// accuracy, a reference INS's 1σ).
  Eigen::Vector3d position_enu_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_enu_mps = Eigen::Vector3d::Zero();  ///< per ENU axis [m/s]
  Eigen::Vector3d attitude_rad = Eigen::Vector3d::Zero();      ///< heading, pitch, roll [rad]
  /// Alignment of the two time scales [s]: a time-tag error τ moves the position
  /// error by −v·τ (v the reference velocity).
  double time_tag_s = 0.0;
  /// Each lever-arm component [m] (body or ENU, as measured).
  double lever_arm_m = 0.0;
};

struct NavCompareOptions {
  /// A terminal epoch whose bracketing reference epochs are further apart than
  /// this is dropped (never interpolated across a gap) [s], > 0. The default
  /// suits truth at 200 Hz and reference INS at ≥ 20 Hz.
  double max_reference_gap_s = 0.1;
  ReferenceSpan span = ReferenceSpan::RequireCover;
  AttitudeInterpolation attitude = AttitudeInterpolation::UnwrappedAngles;
  /// Terminal output point relative to the reference output point, reference body
  /// frame (x forward, y left, z up; frames.hpp) [m]. Position: the reference position
  /// moves by C_b^n·l; velocity by C_b^n·(ω_nb^b × l), ω from the reference
  /// attitude's rate between its bracketing epochs. Needs reference attitude.
  Eigen::Vector3d lever_arm_b_m = Eigen::Vector3d::Zero();
  /// A fixed offset of the terminal's output point from the reference's in local
  /// ENU [m] (a surveyed antenna or mounting offset on a vehicle that does not turn
  /// much, as the road test's `--lever-arm E,N,U` gives it): the reference position
  /// moves by it; velocity is unchanged. Applied after lever_arm_b_m.
  Eigen::Vector3d lever_arm_enu_m = Eigen::Vector3d::Zero();
  /// Added to every terminal time tag before alignment [s].
  double terminal_time_offset_s = 0.0;
  /// ENU origin; default the first reference epoch that has a position. With
  /// ErrorFrame::LocalLevel it only anchors the projection (the errors do not
  /// depend on it).
  std::optional<EnuOrigin> origin;
  /// The frame of the position errors' east/north/up components.
  ErrorFrame error_frame = ErrorFrame::LocalLevel;
  /// The time offset is estimated only when the reference velocity varies by at
  /// least this RMS about its mean [m/s] (else a time offset and a constant
  /// position bias are indistinguishable).
  double time_offset_min_velocity_variation_mps = 0.05;
  /// Type B inputs of the deviation budgets.
  NavReferenceUncertainty reference_uncertainty;
  /// Batches of the Type A batch-means estimate (≥ 2): the terminal record is cut
  /// into this many consecutive blocks of equal epoch count. Each block must be
  /// long against the error's correlation time (minutes for an hour's run).
  std::size_t batches = 10;
  /// Threads a comparison may use (0: the hardware's). The results do not depend
  /// on it: a record is cut into fixed pieces of 2¹⁷ epochs, aligned and
  /// accumulated independently and merged in order.
  unsigned threads = 0;
};

/// One terminal epoch with the reference interpolated to it.
struct AlignedEpoch {
  GpsTimeNs t = 0;                  ///< terminal time tag + offset (reference time scale)
  std::size_t terminal_index = 0;   ///< index into the terminal record
  Eigen::Vector3d position_error_enu_m = Eigen::Vector3d::Zero();    ///< ΔE, ΔN, ΔU (AlignedRecord::error_frame)
  Eigen::Vector3d velocity_error_enu_mps = Eigen::Vector3d::Zero();  ///< Δv_E, Δv_N, Δv_U
  Eigen::Vector3d attitude_error_rad = Eigen::Vector3d::Zero();      ///< Δheading, Δpitch, Δroll, wrapped
  /// Reference velocity at the epoch (recorded, else from the bracketing positions)
  /// [m/s], for the time-offset estimate.
  Eigen::Vector3d reference_velocity_enu_mps = Eigen::Vector3d::Zero();
};

struct AlignedRecord {
  EnuOrigin origin;
  ErrorFrame error_frame = ErrorFrame::LocalLevel;  ///< of position_error_enu_m
  bool position = false;  ///< both records carry position (errors valid)
  bool velocity = false;
  bool attitude = false;
  std::vector<AlignedEpoch> epochs;
  std::size_t terminal_epochs = 0;      ///< size of the terminal record
  std::size_t dropped_outside = 0;      ///< outside the reference span (DropOutside only)
  std::size_t dropped_gap = 0;          ///< inside a reference gap > max_reference_gap_s
  std::size_t dropped_no_solution = 0;  ///< terminal epochs flagged NavSolution::None
  double time_offset_min_velocity_variation_mps = 0.05;  ///< copied from the options
  NavReferenceUncertainty reference_uncertainty;          ///< copied from the options
  std::size_t batches = 10;                               ///< copied from the options
};

/// Aligns `terminal` to `reference`. Both must be non-empty with strictly
/// increasing time tags; a quantity (position, velocity, attitude) is compared
/// when both records carry it, and a record that carries it must carry it in
/// every epoch (terminal epochs flagged NavSolution::None are skipped). Throws
/// for non-finite values, unsorted or duplicated time tags, a reference that
/// does not cover the terminal's span (RequireCover), an empty overlap, no
/// common quantity, a lever arm without reference attitude, or bad options.
AlignedRecord align_records(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                            const NavCompareOptions& options = {});

/// Mean, standard deviation (ddof = 1) and RMS of one error component.
struct AxisStats {
  double mean = 0.0;
  double std = 0.0;
  double rms = 0.0;
  UncertaintyBudget rms_budget;  ///< of rms (the raw record's X/Y/Z and heading/pitch/roll deviations)
};

// Uncertainty budgets of the deviations (JJF 1059.1), of the 3-D δ and alike of
// every RMS over some of its axes (horizontal, vertical, each axis; the sums and
// terms below then run over those axes only). The measurand of δ is the
// terminal's RMS error under the test's conditions: the value repeated runs of the
// same length would scatter about. Components:
//  - Type A, batch means: the run is cut into B blocks (NavCompareOptions::batches);
//    u(δ²) = s(MS_b)/√B of the blocks' mean squares, u(δ) = u(δ²)/(2δ), ν = B − 1.
//    Valid when a block is long against the error's correlation time.
//  - Type B, the reference's own error per axis (NavReferenceUncertainty), as a
//    constant offset b_i over the run: first order c_i = ∂δ/∂b_i = −ē_i/δ, and the
//    second-order term √(½ΣΣ(∂²δ/∂b_i∂b_j)² u_i²u_j²), ∂²δ/∂b_i∂b_j = (δ_ij − c_ic_j)/δ
//    (GUM 5.1.2 note; it dominates when the mean error is small).
//    When these terms exceed √Σu_i² (offsets not small against δ, e.g. δ near 0),
//    that bound replaces them: an offset b moves an RMS by at most |b|.
//  - Type B, the time tags (position only): c = −mean(e·v)/δ, with its second-order
//    term (∂²δ/∂τ² = (mean|v|² − c²)/δ); bounded likewise by √mean|v|²·u_τ.
//  - Type B, the lever arm (position only): c = 1 on √3·u_l, a bound (a lever-arm
//    error l moves the RMS by at most |l|).
// A component whose input uncertainty is zero is left out; a budget without
// components (δ = 0, or too few epochs for two batches) has no U.

/// Formula (1) (simulator) / (3) (road): δ_p = √[Σ(ΔE² + ΔN² + ΔU²)/n], n per run.
struct PositionDeviation {
  double deviation_m = 0.0;
  UncertaintyBudget budget;  ///< of deviation_m [m]
  double horizontal_rms_m = 0.0;  ///< √[Σ(ΔE² + ΔN²)/n]
  double vertical_rms_m = 0.0;    ///< √[ΣΔU²/n]
  UncertaintyBudget horizontal_budget, vertical_budget;  ///< of horizontal_rms_m, vertical_rms_m
  double horizontal_std_m = 0.0;  ///< √(s_E² + s_N²), the within-run horizontal 1σ (§5.6)
  double vertical_std_m = 0.0;    ///< s_U
  /// Empirical quantiles of the horizontal radial error √(ΔE² + ΔN²), linear
  /// interpolation between order statistics (Hyndman–Fan type 7).
  double cep50_m = 0.0;
  double r95_m = 0.0;
  AxisStats east, north, up;
};

/// Formula (7) as corrected: δ_v = √[Σ(Δv_E² + Δv_N² + Δv_U²)/n].
struct VelocityDeviation {
  double deviation_mps = 0.0;
  UncertaintyBudget budget;  ///< of deviation_mps [m/s]
  /// The draft's literal (7), √[Σ(…)] without 1/n: grows with √n. Kept for the raw
  /// record, never a result; `literal_flagged` is always true to say so.
  double deviation_literal = 0.0;
  bool literal_flagged = true;
  AxisStats east, north, up;
};

/// Formula (4) (simulator) / (6) (road): δ_a = √[Σ(Δψ² + Δθ² + Δφ²)/n].
struct AttitudeDeviation {
  double deviation_rad = 0.0;
  UncertaintyBudget budget;  ///< of deviation_rad [rad]
  AxisStats heading, pitch, roll;
};

/// Time offset between the records, by least squares of the position error on
/// the reference velocity with a constant bias per axis:
/// Δp_i = b + v_i·δ  →  δ = Σ(Δp_i − Δp̄)·(v_i − v̄) / Σ|v_i − v̄|² (the offset that
/// minimises the along-track error once constant biases are removed).
struct TimeOffsetEstimate {
  bool observable = false;  ///< false without position or with too little velocity variation
  double offset_s = 0.0;    ///< add to terminal time tags (as terminal_time_offset_s); NaN if !observable
  /// Standard uncertainty from the regression residuals taken as independent: a
  /// lower bound when the errors are autocorrelated (INS drift).
  double u_s = 0.0;
};

struct NavRunResult {
  std::size_t epochs = 0;  ///< aligned epochs n
  ErrorFrame error_frame = ErrorFrame::LocalLevel;  ///< of the east/north/up and horizontal/vertical figures
  std::size_t dropped_outside = 0, dropped_gap = 0, dropped_no_solution = 0;
  GpsTimeNs first_t = 0, last_t = 0;  ///< span of the aligned epochs (reference time scale)
  bool has_position = false, has_velocity = false, has_attitude = false;
  /// Mean reference ground speed √(v_E² + v_N²) over the aligned epochs [m/s].
  double reference_speed_mean_mps = 0.0;
  PositionDeviation position;   ///< zero when !has_position
  VelocityDeviation velocity;   ///< zero when !has_velocity
  AttitudeDeviation attitude;   ///< zero when !has_attitude
  TimeOffsetEstimate time_offset;
};

/// Per-run statistics of an aligned record. Throws for fewer than 2 epochs.
NavRunResult evaluate_run(const AlignedRecord& aligned);
/// align_records + evaluate_run (without storing the aligned record).
NavRunResult compare_run(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                         const NavCompareOptions& options = {});
/// compare_run for several terminal records against one reference: the reference
/// is checked and projected once, and all the runs' pieces are shared out over
/// options.threads. Results in input order, identical to compare_run's. Throws as
/// compare_run; the message names the run ("run 2: …").
std::vector<NavRunResult> compare_runs(std::span<const std::span<const NavEpoch>> terminals,
                                       std::span<const NavEpoch> reference, const NavCompareOptions& options = {});

/// Precision across repeated runs, formulas (2), (5), (8): s_x is the experimental
/// standard deviation (ddof = 1) of the per-run mean error on axis x,
/// σ = √(s_x² + s_y² + s_z²), ν = runs − 1.
struct NavPrecision {
  std::size_t runs = 0;
  bool has_position = false, has_velocity = false, has_attitude = false;  ///< all runs carry it
  double position_m = 0.0;     ///< (2) σ_p
  double velocity_mps = 0.0;   ///< (8) σ_v
  double attitude_rad = 0.0;   ///< (5) σ_a
  Eigen::Vector3d position_axis_m = Eigen::Vector3d::Zero();      ///< s_E, s_N, s_U
  Eigen::Vector3d velocity_axis_mps = Eigen::Vector3d::Zero();    ///< s_vE, s_vN, s_vU
  Eigen::Vector3d attitude_axis_rad = Eigen::Vector3d::Zero();    ///< s_ψ, s_θ, s_φ
  double horizontal_m = 0.0;   ///< √(s_E² + s_N²)
  double vertical_m = 0.0;     ///< s_U
  /// Type A budgets of σ_p, σ_v, σ_a: each s_x² is a variance of ν = runs − 1
  /// degrees of freedom, so u(σ²) = √(Σ 2s_x⁴/ν), u(σ) = u(σ²)/(2σ), with the
  /// Welch–Satterthwaite ν of the sum, (Σs_x²)²/Σ(s_x⁴/ν). Empty when σ = 0.
  UncertaintyBudget position_budget, velocity_budget, attitude_budget;
};
/// Throws for fewer than two runs.
NavPrecision precision_across_runs(std::span<const NavRunResult> runs);

// ---------------------------------------------------------------------------
// Hold after a GNSS outage (§7.2.8, formula (9)).

struct OutageOptions {
  /// Time of the cut on the terminal's time scale (as recorded); default: the
  /// first NavSolution::InertialOnly epoch that follows an aided epoch.
  std::optional<GpsTimeNs> cut_t;
  /// Hold times after the cut [s], each > 0.
  std::vector<double> after_s{60.0, 600.0, 3600.0};
  /// The error at t_cut + T is interpolated between the aligned epochs around it
  /// when they are at most this far apart [s] (the terminal records at ≥ 10 Hz).
  double max_terminal_gap_s = 1.0;
};

struct OutageHoldPoint {
  double after_s = 0.0;
  /// False when t_cut + T is not bracketed by aligned epochs (record too short or
  /// a gap); the values are then NaN.
  bool available = false;
  Eigen::Vector3d error_enu_m = Eigen::Vector3d::Zero();  ///< at t_cut + T (OutageHold::error_frame)
  double error_3d_m = 0.0;    ///< (9) √(ΔE² + ΔN² + ΔU²) at t_cut + T
  double horizontal_m = 0.0;  ///< √(ΔE² + ΔN²)
  double vertical_m = 0.0;    ///< |ΔU|
  double rms_3d_m = 0.0;      ///< RMS of the 3-D error over the aligned epochs in [t_cut, t_cut + T]
  double max_3d_m = 0.0;      ///< maximum of the same
  std::size_t epochs = 0;     ///< aligned epochs in the interval
  /// Budget of error_3d_m: this run's error at t_cut + T, so Type B only (the
  /// reference, the time tags and the lever arm as for the deviations, with ē the
  /// error at that epoch). Empty when no input uncertainty is given.
  UncertaintyBudget budget;
  /// The same for horizontal_m (east and north) and vertical_m (up): the
  /// reference's east/north (up) terms, the time tags with the horizontal
  /// (vertical) velocity, the lever arm as for the 3-D error.
  UncertaintyBudget horizontal_budget;
  UncertaintyBudget vertical_budget;
};

struct OutageHold {
  GpsTimeNs cut_t = 0;       ///< terminal time scale
  ErrorFrame error_frame = ErrorFrame::LocalLevel;  ///< of error_enu_m, horizontal_m, vertical_m
  bool cut_detected = false; ///< true when found from the solution flags
  std::vector<OutageHoldPoint> hold;
};

/// The first InertialOnly epoch that follows an epoch with another (aided)
/// solution. Throws when there is none ("give the cut time").
GpsTimeNs find_outage_cut(std::span<const NavEpoch> terminal);

/// Throws as align_records, and when the records carry no position or the cut
/// lies outside the aligned span.
OutageHold outage_hold(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                       const OutageOptions& outage = {}, const NavCompareOptions& options = {});

// ---------------------------------------------------------------------------
// Road comparison method (§7.2.5.2, §7.2.6 road): formulas (3) and (6), with the
// draft's suggestions checked. (3) is defined on station-centred ENU
// coordinates; its value, a 3-D distance, is the same in every frame. The
// east/north/up and horizontal/vertical figures are in compare.error_frame:
// the local level at each reference epoch by default, the station-centred
// frame of the specification's coordinates with ErrorFrame::StationCentred.

struct RoadTestOptions {
  NavCompareOptions compare;  ///< its `origin` is ignored: the station is the origin
  /// The station (origin of the station-centred frame); default the first
  /// reference epoch with a position.
  std::optional<EnuOrigin> station;
  std::size_t suggested_min_points = 1200;  ///< "≥ 1200 points suggested"
  double suggested_min_speed_mps = 0.5;     ///< "≥ 0.5 m/s suggested"
};

struct RoadTestResult {
  NavRunResult run;
  EnuOrigin station;
  double position_deviation_m = 0.0;    ///< (3)
  double attitude_deviation_rad = 0.0;  ///< (6)
  std::size_t points = 0;               ///< aligned epochs
  bool few_points_warning = false;      ///< points < suggested_min_points
  double mean_speed_mps = 0.0;          ///< mean reference ground speed √(v_E² + v_N²)
  bool low_speed_warning = false;       ///< mean_speed_mps < suggested_min_speed_mps
};

RoadTestResult road_test(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                         const RoadTestOptions& options = {});

}  // namespace navcal::core
