#include "navcal/core/record_compare.hpp"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "navcal/core/units.hpp"
#include "analysis_buffer.hpp"

namespace navcal::core {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// Angle wrapped to [−π, π).
double wrap_pi(double x) { return x - kTwoPi * std::floor((x + std::numbers::pi) * (1.0 / kTwoPi)); }

Eigen::Vector3d wrap_pi(const Eigen::Vector3d& v) { return {wrap_pi(v.x()), wrap_pi(v.y()), wrap_pi(v.z())}; }

std::string time_text(GpsTimeNs t) { return std::to_string(t) + " ns"; }

[[noreturn]] void fail(const char* record, std::size_t i, GpsTimeNs t, const std::string& what) {
  throw std::invalid_argument(std::string(record) + " record, epoch " + std::to_string(i) + " (t = " + time_text(t) +
                              "): " + what);
}

/// Which quantities a record carries; every considered epoch must agree.
struct Presence {
  bool position = false, velocity = false, attitude = false;
};

/// 0: none of the values is present (all NaN); 1: all finite. Throws for an
/// infinity or a partly present triple.
bool triple_present(const char* record, std::size_t i, GpsTimeNs t, const char* name, double a, double b, double c) {
  if (std::isfinite(a) && std::isfinite(b) && std::isfinite(c)) return true;  // the common case
  const double v[3] = {a, b, c};
  int finite = 0;
  for (double x : v) {
    if (std::isinf(x)) fail(record, i, t, std::string(name) + " is not finite; repair or remove the epoch");
    if (std::isfinite(x)) ++finite;
  }
  if (finite != 0 && finite != 3)
    fail(record, i, t, std::string(name) + " is partly missing (NaN); repair or remove the epoch");
  return finite == 3;
}

/// Validates a record epoch by epoch: strictly increasing time tags, no
/// infinities, every quantity present in all considered epochs or in none (the
/// first considered epoch decides). Terminal epochs flagged None are not
/// considered (but must still be in time order).
class RecordChecker {
 public:
  RecordChecker(std::span<const NavEpoch> rec, const char* name, bool skip_no_solution)
      : rec_(rec), name_(name), skip_(skip_no_solution) {
    if (rec.empty()) throw std::invalid_argument(std::string(name) + " record is empty");
    while (first_ < rec.size() && skip_ && rec[first_].solution == NavSolution::None) ++first_;
    if (first_ == rec.size()) throw std::invalid_argument(std::string(name) + " record has no epoch with a solution");
    p_ = presence_of(first_);
  }
  const Presence& presence() const { return p_; }

  void check(std::size_t i) const {
    const NavEpoch& e = rec_[i];
    if (i > 0 && !(e.t > rec_[i - 1].t))
      fail(name_, i, e.t,
           "time tag is " + std::string(e.t == rec_[i - 1].t ? "duplicated" : "earlier than the previous epoch's") +
               "; sort the record and remove duplicated epochs");
    if (skip_ && e.solution == NavSolution::None) return;
    const Presence q = presence_of(i);
    auto mismatch = [&](bool have, bool had, const char* what) {
      if (have != had)
        fail(name_, i, e.t,
             std::string(have ? "has " : "lacks ") + what + " while epoch " + std::to_string(first_) +
                 (had ? " has it" : " lacks it") + "; a record must carry a quantity in every epoch "
                 "(flag epochs without a solution as NavSolution::None)");
    };
    mismatch(q.position, p_.position, "position");
    mismatch(q.velocity, p_.velocity, "velocity");
    mismatch(q.attitude, p_.attitude, "attitude");
  }
  void check_all() const {
    for (std::size_t i = 0; i < rec_.size(); ++i) check(i);
  }

 private:
  Presence presence_of(std::size_t i) const {
    const NavEpoch& e = rec_[i];
    // The common case, all nine values finite, without the detailed checks.
    if (std::isfinite(e.lat_rad) && std::isfinite(e.lon_rad) && std::isfinite(e.height_m) &&
        e.v_enu_mps.allFinite() && std::isfinite(e.heading_rad) && std::isfinite(e.pitch_rad) &&
        std::isfinite(e.roll_rad) && std::abs(e.lat_rad) <= std::numbers::pi / 2)
      return Presence{true, true, true};
    Presence q;
    q.position = triple_present(name_, i, e.t, "position (lat, lon, height)", e.lat_rad, e.lon_rad, e.height_m);
    q.velocity = triple_present(name_, i, e.t, "velocity", e.v_enu_mps.x(), e.v_enu_mps.y(), e.v_enu_mps.z());
    q.attitude =
        triple_present(name_, i, e.t, "attitude (heading, pitch, roll)", e.heading_rad, e.pitch_rad, e.roll_rad);
    if (q.position && !(std::abs(e.lat_rad) <= std::numbers::pi / 2))
      fail(name_, i, e.t, "latitude outside [-90°, 90°]");
    return q;
  }

  std::span<const NavEpoch> rec_;
  const char* name_;
  bool skip_;
  std::size_t first_ = 0;
  Presence p_;
};

/// C_b^NED of the aerospace Z-Y-X sequence (heading ψ, pitch θ, roll φ), body
/// frame x forward, y right, z down (the draft's (C.1)); navcal's C_b_n of
/// frames.hpp is T_enu_ned·this·T_frd_flu.
Eigen::Quaterniond q_b_ned(double heading, double pitch, double roll) {
  return Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
}

/// NED → ENU axis permutation.
Eigen::Matrix3d C_ned_enu() {
  Eigen::Matrix3d T;
  T << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return T;
}

Eigen::Vector3d euler_from_C_b_ned(const Eigen::Matrix3d& C) {
  const double pitch = -std::asin(std::clamp(C(2, 0), -1.0, 1.0));
  return {std::atan2(C(1, 0), C(0, 0)), pitch, std::atan2(C(2, 1), C(2, 2))};
}

/// Type 7 quantiles at 50 % and 95 % of x[0 … n), n ≥ 2 (reordered in place).
/// After selecting the 95 % order statistic everything smaller is in front of
/// it, so the median is selected within that part only.
std::pair<double, double> median_and_p95(double* x, std::size_t n) {
  const double h95 = (static_cast<double>(n) - 1.0) * 0.95;
  const auto lo95 = static_cast<std::size_t>(std::floor(h95));
  std::nth_element(x, x + lo95, x + n);
  const double a95 = x[lo95];
  const double b95 = lo95 + 1 < n ? *std::min_element(x + lo95 + 1, x + n) : a95;
  const double q95 = a95 + (h95 - static_cast<double>(lo95)) * (b95 - a95);
  const double h50 = (static_cast<double>(n) - 1.0) * 0.5;
  const auto lo50 = static_cast<std::size_t>(std::floor(h50));
  if (lo50 >= lo95) return {q95, q95};  // tiny n: both fall between the same order statistics
  std::nth_element(x, x + lo50, x + lo95);
  const double a50 = x[lo50];
  const double b50 = *std::min_element(x + lo50 + 1, x + lo95 + 1);  // x[lo95] bounds the rest
  return {a50 + (h50 - static_cast<double>(lo50)) * (b50 - a50), q95};
}

void check_options(const NavCompareOptions& o) {
  if (!(o.max_reference_gap_s > 0.0) || !std::isfinite(o.max_reference_gap_s))
    throw std::invalid_argument("record comparison: max_reference_gap_s must be finite and > 0");
  if (!o.lever_arm_b_m.allFinite()) throw std::invalid_argument("record comparison: lever arm must be finite");
  if (!o.lever_arm_enu_m.allFinite()) throw std::invalid_argument("record comparison: ENU lever arm must be finite");
  if (!std::isfinite(o.terminal_time_offset_s))
    throw std::invalid_argument("record comparison: terminal_time_offset_s must be finite");
  if (!(o.time_offset_min_velocity_variation_mps >= 0.0))
    throw std::invalid_argument("record comparison: time_offset_min_velocity_variation_mps must be >= 0");
  const NavReferenceUncertainty& u = o.reference_uncertainty;
  auto nonneg = [](const Eigen::Vector3d& v) { return v.allFinite() && v.minCoeff() >= 0.0; };
  if (!nonneg(u.position_enu_m) || !nonneg(u.velocity_enu_mps) || !nonneg(u.attitude_rad) ||
      !(u.time_tag_s >= 0.0 && std::isfinite(u.time_tag_s)) || !(u.lever_arm_m >= 0.0 && std::isfinite(u.lever_arm_m)))
    throw std::invalid_argument("record comparison: the reference uncertainties must be finite and >= 0");
  if (o.batches < 2)
    throw std::invalid_argument("record comparison: batches must be >= 2, got " + std::to_string(o.batches));
}

}  // namespace

const char* to_string(ErrorFrame f) { return f == ErrorFrame::StationCentred ? "station_centred" : "local_level"; }

// ---------------------------------------------------------------------------
// LocalEnuProjection

LocalEnuProjection::LocalEnuProjection(const EnuOrigin& origin) : origin_(origin) {
  if (!std::isfinite(origin.lat_rad) || !std::isfinite(origin.lon_rad) || !std::isfinite(origin.height_m) ||
      !(std::abs(origin.lat_rad) <= std::numbers::pi / 2))
    throw std::invalid_argument("ENU origin must be finite with latitude in [-90°, 90°]");
  // The origin and the rotation come from GeographicLib: M rotates ENU at the
  // origin into ECEF (v_ecef = M·v_enu), so its transpose maps ECEF to ENU.
  const GeographicLib::LocalCartesian lc(rad_to_deg(origin.lat_rad), rad_to_deg(origin.lon_rad), origin.height_m);
  a_m_ = GeographicLib::Geocentric::WGS84().EquatorialRadius();
  const double f = GeographicLib::Geocentric::WGS84().Flattening();
  e2_ = f * (2.0 - f);
  double X = 0, Y = 0, Z = 0;
  std::vector<double> M(9);
  GeographicLib::Geocentric::WGS84().Forward(lc.LatitudeOrigin(), lc.LongitudeOrigin(), lc.HeightOrigin(), X, Y, Z,
                                             M);
  origin_ecef_m_ = {X, Y, Z};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R_ecef_enu_(c, r) = M[static_cast<std::size_t>(3 * r + c)];
}

Eigen::Vector3d LocalEnuProjection::forward(double lat_rad, double lon_rad, double height_m) const {
  Anchor a;
  return forward(lat_rad, lon_rad, height_m, a);
}

Eigen::Vector3d LocalEnuProjection::forward(double lat_rad, double lon_rad, double height_m, Anchor& a) const {
  return R_ecef_enu_ * (ecef_m(lat_rad, lon_rad, height_m, a) - origin_ecef_m_);
}

void LocalEnuProjection::trig(double lat_rad, double lon_rad, Anchor& a, double& sp, double& cp, double& sl,
                              double& cl) const {
  // Beyond 0.02 rad (≈ 130 km) from the anchor, evaluate exactly and re-anchor;
  // within it, the 9th-order Taylor remainder of sin/cos is < 1e-23.
  constexpr double kMaxDelta = 0.02;
  const double dlat = lat_rad - a.lat, dlon = lon_rad - a.lon;
  if (!a.valid || !(std::abs(dlat) <= kMaxDelta) || !(std::abs(dlon) <= kMaxDelta)) {
    sp = std::sin(lat_rad);
    cp = std::cos(lat_rad);
    sl = std::sin(lon_rad);
    cl = std::cos(lon_rad);
    const double w = 1.0 - e2_ * sp * sp;
    a = Anchor{true, lat_rad, lon_rad, sp, cp, sl, cl, w, a_m_ / std::sqrt(w)};
  } else {
    // sin δ and cos δ − 1 by their series, then exact angle addition.
    // (Multiplications by reciprocals: a division by a constant is not turned
    // into one without -ffast-math, and this runs twice per epoch.)
    auto sin_small = [](double d) {
      const double d2 = d * d;
      return d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0) *
                                                                                 (1.0 - d2 * (1.0 / 72.0)))));
    };
    auto cosm1_small = [](double d) {
      const double d2 = d * d;
      return -d2 * 0.5 *
             (1.0 - d2 * (1.0 / 12.0) *
                        (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0) * (1.0 - d2 * (1.0 / 90.0)))));
    };
    const double s1 = sin_small(dlat), c1 = cosm1_small(dlat);
    const double s2 = sin_small(dlon), c2 = cosm1_small(dlon);
    sp = a.sin_lat + (a.sin_lat * c1 + a.cos_lat * s1);
    cp = a.cos_lat + (a.cos_lat * c1 - a.sin_lat * s1);
    sl = a.sin_lon + (a.sin_lon * c2 + a.cos_lon * s2);
    cl = a.cos_lon + (a.cos_lon * c2 - a.sin_lon * s2);
  }
}

Eigen::Vector3d LocalEnuProjection::ecef_m(double lat_rad, double lon_rad, double height_m, Anchor& a) const {
  double sp, cp, sl, cl;
  trig(lat_rad, lon_rad, a, sp, cp, sl, cl);
  double N;
  if (sp == a.sin_lat) {
    N = a.prime_vertical_m;
  } else {
    // N = N₀·(1 + u)^(−1/2), u = (w − w₀)/w₀, |u| < 3e-4 within kMaxDelta: the
    // binomial series to u⁴ leaves < 1e-18 relative (saves a sqrt and a division).
    const double u = -e2_ * (sp - a.sin_lat) * (sp + a.sin_lat) / a.w;
    N = a.prime_vertical_m *
        (1.0 + u * (-0.5 + u * (3.0 / 8.0 + u * (-5.0 / 16.0 + u * (35.0 / 128.0)))));
  }
  return {(N + height_m) * cp * cl, (N + height_m) * cp * sl, (N * (1.0 - e2_) + height_m) * sp};
}

Eigen::Matrix3d LocalEnuProjection::R_ecef_enu_at(double lat_rad, double lon_rad, Anchor& a) const {
  double sp, cp, sl, cl;
  trig(lat_rad, lon_rad, a, sp, cp, sl, cl);
  Eigen::Matrix3d R;
  R << -sl, cl, 0.0,  //
      -sp * cl, -sp * sl, cp,  //
      cp * cl, cp * sl, sp;
  return R;
}

// ---------------------------------------------------------------------------
// Alignment

namespace {

/// The reference, checked once and with the ECEF positions of the epochs any of
/// the terminals can touch, for one or several alignments.
struct PreparedReference {
  std::span<const NavEpoch> rec;
  Presence presence;
  bool has_origin = false;
  EnuOrigin origin;
  std::optional<LocalEnuProjection> proj;  ///< when the reference carries position
  std::size_t ecef_first = 0;                ///< index of the first projected epoch in rec
  std::size_t ecef_count = 0;                ///< projected epochs
  detail::LargeBuffer<double> ecef{0};       ///< rec[ecef_first …] in ECEF [m], x y z per epoch
  /// The ECEF position of rec[j]. Outside the projected span only for a terminal
  /// whose time tags go back later on (an epoch beyond its last tag): that
  /// comparison throws at the out-of-order epoch, so the value computed here is
  /// never part of a result.
  Eigen::Vector3d ecef_at(std::size_t j) const {
    if (j - ecef_first < ecef_count) return Eigen::Map<const Eigen::Vector3d>(ecef.data() + 3 * (j - ecef_first));
    LocalEnuProjection::Anchor a;
    return proj->ecef_m(rec[j].lat_rad, rec[j].lon_rad, rec[j].height_m, a);
  }
};

/// Terminal epochs per piece of a comparison: the pieces are aligned and
/// accumulated independently (on several threads when there are) and merged in
/// order. Fixed, so that the results do not depend on the number of threads.
constexpr std::size_t kPieceEpochs = std::size_t{1} << 17;

/// Epochs per block of the reference projection: each block starts from a fresh
/// anchor, so the positions do not depend on how the blocks are shared out.
constexpr std::size_t kProjectionBlock = std::size_t{1} << 15;

unsigned thread_count(unsigned requested, std::size_t tasks) {
  unsigned n = requested != 0 ? requested : std::max(1u, std::thread::hardware_concurrency());
  return static_cast<unsigned>(std::min<std::size_t>(n, std::max<std::size_t>(tasks, 1)));
}

/// Runs task(i) for i in [0, n) on up to `threads` threads (the caller's among them).
template <class Task>
void parallel_for(std::size_t n, unsigned threads, Task&& task) {
  if (threads <= 1 || n <= 1) {
    for (std::size_t i = 0; i < n; ++i) task(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i = next++; i < n; i = next++) task(i);
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (unsigned k = 1; k < threads; ++k) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
}

/// Checks the reference and projects the epochs that bracket [t_min, t_max]
/// (terminal times with the offset applied). Tasks must not throw (they do not:
/// the positions were checked before).
PreparedReference prepare_reference(std::span<const NavEpoch> reference, const NavCompareOptions& o, GpsTimeNs t_min,
                                    GpsTimeNs t_max, unsigned threads) {
  PreparedReference r;
  r.rec = reference;
  const RecordChecker ref_check(reference, "reference", false);
  ref_check.check_all();
  r.presence = ref_check.presence();
  if (r.presence.position) {
    r.origin = o.origin.value_or(
        EnuOrigin{reference.front().lat_rad, reference.front().lon_rad, reference.front().height_m});
    r.has_origin = true;
    r.proj.emplace(r.origin);
    auto by_time = [](const NavEpoch& e, GpsTimeNs t) { return e.t < t; };
    const auto lo = std::lower_bound(reference.begin(), reference.end(), t_min, by_time);
    const auto hi = std::lower_bound(reference.begin(), reference.end(), t_max, by_time);
    // One epoch either side for the bracketing pairs and the rates at exact hits.
    const std::size_t first = static_cast<std::size_t>(std::max<std::ptrdiff_t>(lo - reference.begin() - 1, 0));
    const std::size_t last = std::min(static_cast<std::size_t>(hi - reference.begin()) + 2, reference.size());
    // Whole blocks of the reference's own indices, so that every epoch's position
    // is computed from the same anchor whatever span is asked for.
    r.ecef_first = first / kProjectionBlock * kProjectionBlock;
    const std::size_t end = last > first ? std::min(reference.size(), (last + kProjectionBlock - 1) / kProjectionBlock * kProjectionBlock) : r.ecef_first;
    r.ecef_count = end - r.ecef_first;
    r.ecef = detail::LargeBuffer<double>(3 * r.ecef_count);
    const std::size_t blocks = (r.ecef_count + kProjectionBlock - 1) / kProjectionBlock;
    parallel_for(blocks, thread_count(threads, blocks), [&](std::size_t b) {
      LocalEnuProjection::Anchor anchor;
      const std::size_t stop = std::min(r.ecef_count, (b + 1) * kProjectionBlock);
      for (std::size_t k = b * kProjectionBlock; k < stop; ++k) {
        const NavEpoch& e = reference[r.ecef_first + k];
        Eigen::Map<Eigen::Vector3d>(r.ecef.data() + 3 * k) = r.proj->ecef_m(e.lat_rad, e.lon_rad, e.height_m, anchor);
      }
    });
  } else if (o.origin) {
    r.origin = *o.origin;
    r.has_origin = true;
  }
  return r;
}

/// The span of a terminal's time tags with the offset applied, from its first
/// and last epochs (the order is checked while aligning).
std::pair<GpsTimeNs, GpsTimeNs> terminal_span(std::span<const NavEpoch> terminal, const NavCompareOptions& o) {
  if (terminal.empty()) return {0, 0};
  const auto offset_ns = static_cast<GpsTimeNs>(std::llround(o.terminal_time_offset_s * 1e9));
  return {terminal.front().t + offset_ns, terminal.back().t + offset_ns};
}

/// The alignment proper of terminal epochs [i0, i1): fills `out`'s summary (not its
/// epochs; the drop counts of this range) and hands every aligned epoch to
/// `visit`, so that a comparison can accumulate its statistics without storing
/// the aligned record. Returns the number of aligned epochs (see require_aligned).
template <class Visit>
std::size_t align_visit(std::span<const NavEpoch> terminal, std::size_t i0, std::size_t i1,
                        const PreparedReference& prep, const NavCompareOptions& o, AlignedRecord& out, Visit&& visit) {
  check_options(o);
  const std::span<const NavEpoch> reference = prep.rec;
  // The terminal is checked epoch by epoch inside the alignment loop (one pass
  // over it instead of two); the reference was checked whole when prepared.
  const RecordChecker term_check(terminal, "terminal", true);
  const Presence pt = term_check.presence();
  const Presence pr = prep.presence;
  out.position = pt.position && pr.position;
  out.velocity = pt.velocity && pr.velocity;
  out.attitude = pt.attitude && pr.attitude;
  out.terminal_epochs = terminal.size();
  out.time_offset_min_velocity_variation_mps = o.time_offset_min_velocity_variation_mps;
  out.reference_uncertainty = o.reference_uncertainty;
  out.batches = o.batches;
  if (!out.position && !out.velocity && !out.attitude)
    throw std::invalid_argument("record comparison: the terminal and reference records share no quantity "
                                "(position, velocity or attitude) to compare");
  const bool lever = o.lever_arm_b_m.squaredNorm() > 0.0;
  // The attitude algebra below works in forward-right-down body axes with the
  // NED-form Z-Y-X sequence (the draft's (C.1)); the lever arm is given in
  // navcal's forward-left-up axes (frames.hpp): C_b^n·l is the same vector either way.
  const Eigen::Vector3d lever_frd(o.lever_arm_b_m.x(), -o.lever_arm_b_m.y(), -o.lever_arm_b_m.z());
  if (lever && !pr.attitude)
    throw std::invalid_argument("record comparison: a lever arm needs the reference attitude, which the reference "
                                "record lacks; set the lever arm to zero or use a reference with attitude");

  const auto offset_ns = static_cast<GpsTimeNs>(std::llround(o.terminal_time_offset_s * 1e9));
  const GpsTimeNs ref_first = reference.front().t, ref_last = reference.back().t;
  if (o.span == ReferenceSpan::RequireCover &&
      (terminal.front().t + offset_ns < ref_first || terminal.back().t + offset_ns > ref_last))
    throw std::invalid_argument(
        "record comparison: the reference [" + time_text(ref_first) + ", " + time_text(ref_last) +
        "] does not cover the terminal's span [" + time_text(terminal.front().t + offset_ns) + ", " +
        time_text(terminal.back().t + offset_ns) +
        "] (time offset applied); record the truth over the whole run or choose ReferenceSpan::DropOutside");

  const LocalEnuProjection* proj = out.position ? &*prep.proj : nullptr;
  if (prep.has_origin) out.origin = prep.origin;
  out.error_frame = o.error_frame;
  const bool station = o.error_frame == ErrorFrame::StationCentred;
  LocalEnuProjection::Anchor anchor_term, anchor_ref;
  // Interpolating in ECEF is interpolating in ENU (an affine map); the error is
  // rotated into ENU once: Δp = R·(X_terminal − X_reference).
  auto ref_ecef = [&](std::size_t j) { return prep.ecef_at(j); };
  const Eigen::Matrix3d T = C_ned_enu();
  const auto max_gap_ns = static_cast<GpsTimeNs>(std::llround(o.max_reference_gap_s * 1e9));

  std::size_t aligned = 0;
  const std::size_t M = reference.size();
  // The bracket index: the last reference epoch at or before the range's first time.
  std::size_t j = 0;
  if (i0 > 0 && i0 < terminal.size()) {
    const GpsTimeNs t0 = terminal[i0].t + offset_ns;
    const auto it = std::upper_bound(reference.begin(), reference.end(), t0,
                                     [](GpsTimeNs t, const NavEpoch& e) { return t < e.t; });
    j = it == reference.begin() ? 0 : static_cast<std::size_t>(it - reference.begin()) - 1;
  }
  for (std::size_t i = i0; i < i1; ++i) {
    term_check.check(i);
    const NavEpoch& te = terminal[i];
    if (te.solution == NavSolution::None) {
      ++out.dropped_no_solution;
      continue;
    }
    const GpsTimeNs t = te.t + offset_ns;
    if (t < ref_first || t > ref_last) {
      ++out.dropped_outside;  // never extrapolate
      continue;
    }
    while (j + 1 < M && reference[j + 1].t <= t) ++j;
    // Bracket [ja, jb] with weight f on jb; an exact hit uses ref[j] alone but
    // still takes the rates (velocity, attitude) from a neighbouring pair.
    std::size_t ja = j, jb = j;
    double f = 0.0;
    bool pair_ok = false;
    if (reference[j].t == t) {
      if (j + 1 < M && reference[j + 1].t - reference[j].t <= max_gap_ns) {
        jb = j + 1;
      } else if (j > 0 && reference[j].t - reference[j - 1].t <= max_gap_ns) {
        ja = j - 1;
        f = 1.0;
      }
      pair_ok = ja != jb;
    } else {
      jb = j + 1;
      const GpsTimeNs dt = reference[jb].t - reference[ja].t;
      if (dt > max_gap_ns) {
        ++out.dropped_gap;
        continue;
      }
      f = static_cast<double>(t - reference[ja].t) / static_cast<double>(dt);
      pair_ok = true;
    }
    const NavEpoch& ra = reference[ja];
    const NavEpoch& rb = reference[jb];
    const double pair_dt = pair_ok ? seconds_between(ra.t, rb.t) : 0.0;

    AlignedEpoch ae;
    ae.t = t;
    ae.terminal_index = i;

    // Reference attitude at t (needed for the attitude error and the lever arm).
    Eigen::Vector3d att_ref = Eigen::Vector3d::Zero();
    if (pr.attitude) {
      if (o.attitude == AttitudeInterpolation::Slerp) {
        const Eigen::Quaterniond q =
            q_b_ned(ra.heading_rad, ra.pitch_rad, ra.roll_rad).slerp(f, q_b_ned(rb.heading_rad, rb.pitch_rad, rb.roll_rad));
        att_ref = euler_from_C_b_ned(q.toRotationMatrix());
      } else {
        att_ref = {ra.heading_rad + f * wrap_pi(rb.heading_rad - ra.heading_rad),
                   ra.pitch_rad + f * (rb.pitch_rad - ra.pitch_rad),
                   ra.roll_rad + f * wrap_pi(rb.roll_rad - ra.roll_rad)};
      }
    }
    Eigen::Matrix3d C_b_enu = Eigen::Matrix3d::Identity();  // FRD body → ENU
    if (lever) C_b_enu = T * q_b_ned(att_ref.x(), att_ref.y(), att_ref.z()).toRotationMatrix();

    if (out.position) {
      const Eigen::Vector3d Xa = ref_ecef(ja), Xb = ref_ecef(jb);
      const Eigen::Vector3d X_term = proj->ecef_m(te.lat_rad, te.lon_rad, te.height_m, anchor_term);
      // The local level at the reference position of this epoch (its geodetic
      // coordinates interpolated as its ECEF position is): the lever arms and
      // the reference's own velocity are local-level quantities.
      const Eigen::Matrix3d R_local = proj->R_ecef_enu_at(
          ra.lat_rad + f * (rb.lat_rad - ra.lat_rad), ra.lon_rad + f * wrap_pi(rb.lon_rad - ra.lon_rad), anchor_ref);
      Eigen::Vector3d e = R_local * (X_term - (Xa + f * (Xb - Xa)));
      if (lever) e -= C_b_enu * lever_frd;
      e -= o.lever_arm_enu_m;
      ae.position_error_enu_m = station ? Eigen::Vector3d(proj->R_ecef_enu() * (R_local.transpose() * e)) : e;
      if (!pr.velocity && pair_ok) ae.reference_velocity_enu_mps = R_local * (Xb - Xa) / pair_dt;
    }
    if (pr.velocity) ae.reference_velocity_enu_mps = ra.v_enu_mps + f * (rb.v_enu_mps - ra.v_enu_mps);
    if (out.velocity) {
      Eigen::Vector3d v_ref = ae.reference_velocity_enu_mps;
      if (lever && pair_ok) {
        // Body rate from the attitude change across the pair: C_a^T C_b = exp([ω×]Δt).
        const Eigen::Matrix3d Ca = q_b_ned(ra.heading_rad, ra.pitch_rad, ra.roll_rad).toRotationMatrix();
        const Eigen::Matrix3d Cb = q_b_ned(rb.heading_rad, rb.pitch_rad, rb.roll_rad).toRotationMatrix();
        const Eigen::AngleAxisd inc(Ca.transpose() * Cb);
        const Eigen::Vector3d omega_b = inc.axis() * (inc.angle() / pair_dt);
        v_ref += C_b_enu * omega_b.cross(lever_frd);
      }
      ae.velocity_error_enu_mps = te.v_enu_mps - v_ref;
    }
    if (out.attitude)
      ae.attitude_error_rad = wrap_pi(Eigen::Vector3d(te.heading_rad, te.pitch_rad, te.roll_rad) - att_ref);
    visit(static_cast<const AlignedEpoch&>(ae));
    ++aligned;
  }
  return aligned;
}

/// Throws when no terminal epoch was aligned, saying why.
void require_aligned(std::size_t aligned, const AlignedRecord& out, const NavCompareOptions& o,
                     std::span<const NavEpoch> reference) {
  const GpsTimeNs ref_first = reference.front().t, ref_last = reference.back().t;
  if (aligned == 0) {
    if (out.dropped_gap > 0)
      throw std::invalid_argument("record comparison: no terminal epoch could be aligned: every epoch inside the "
                                  "reference span falls in a reference gap larger than " +
                                  std::to_string(o.max_reference_gap_s) + " s; raise max_reference_gap_s or repair the "
                                  "reference");
    throw std::invalid_argument("record comparison: empty overlap: no terminal epoch with a solution lies within the "
                                "reference span [" + time_text(ref_first) + ", " + time_text(ref_last) +
                                "]; check both records' time scales (GPST) and the time offset");
  }
}

}  // namespace

AlignedRecord align_records(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                            const NavCompareOptions& o) {
  if (terminal.empty()) throw std::invalid_argument("terminal record is empty");
  const auto [t0, t1] = terminal_span(terminal, o);
  const PreparedReference prep = prepare_reference(reference, o, t0, t1, 1);
  AlignedRecord out;
  out.epochs.reserve(terminal.size());
  // Piece by piece as compare_run does (each piece starts its own projection
  // anchor), so that evaluate_run of this gives compare_run's numbers exactly.
  std::size_t n = 0;
  for (std::size_t i0 = 0; i0 < terminal.size(); i0 += kPieceEpochs)
    n += align_visit(terminal, i0, std::min(terminal.size(), i0 + kPieceEpochs), prep, o, out,
                     [&out](const AlignedEpoch& e) { out.epochs.push_back(e); });
  require_aligned(n, out, o, reference);
  return out;
}

// ---------------------------------------------------------------------------
// Per-run statistics

namespace {

/// One batch of the Type A batch-means estimate: epochs and sums of the squared
/// errors, per component (position E N U, velocity E N U, heading pitch roll).
struct Block {
  std::size_t n = 0;
  double sq[9] = {};
};

/// What the budget of an RMS over some axes of one quantity is made of
/// (record_compare.hpp, "Uncertainty budgets"): δ_S = √(Σ_{i∈S} mean(e_i²)).
struct DeviationInputs {
  double delta = 0.0;             ///< δ_S
  int quantity = 0;               ///< 0 position, 1 velocity, 2 attitude (Block::sq[3q + i])
  bool axis[3] = {true, true, true};  ///< S
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();         ///< ē per axis
  Eigen::Vector3d u_reference = Eigen::Vector3d::Zero();  ///< 1σ of the reference per axis
  // Position only:
  double time_tag_s = 0.0;                                 ///< 1σ of the time tags
  Eigen::Vector3d mean_error_velocity = Eigen::Vector3d::Zero();  ///< mean(e_i·v_i) per axis
  Eigen::Vector3d mean_velocity_sq = Eigen::Vector3d::Zero();     ///< mean(v_i²) per axis
  double lever_arm_m = 0.0;                                ///< 1σ of each lever-arm component
};

constexpr const char* kQuantityName[3] = {"position", "velocity", "attitude"};
constexpr const char* kAxisName[3][3] = {{"east", "north", "up"}, {"east", "north", "up"}, {"heading", "pitch", "roll"}};

UncertaintyComponent type_b_normal(std::string name, double u, double sensitivity) {
  return UncertaintyComponent{std::move(name), UncertaintyType::B, Distribution::Normal, u, sensitivity};
}

/// The Type B components of δ_S from a constant reference offset b_i per axis:
/// first order c_i = −ē_i/δ and the second-order term (record_compare.hpp).
void add_reference_terms(UncertaintyBudget& b, const DeviationInputs& in) {
  const std::string quantity = kQuantityName[in.quantity];
  Eigen::Vector3d c = Eigen::Vector3d::Zero(), u = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i)
    if (in.axis[i]) c[i] = -in.mean[i] / in.delta, u[i] = in.u_reference[i];
  double first2 = 0.0, s2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    first2 += c[i] * c[i] * u[i] * u[i];
    for (int j = 0; j < 3; ++j) {
      const double h = ((i == j ? 1.0 : 0.0) - c[i] * c[j]) / in.delta;
      s2 += 0.5 * h * h * u[i] * u[i] * u[j] * u[j];
    }
  }
  // The series only holds while the offsets are small against δ. Whatever they
  // are, an offset b moves an RMS by at most |b| (triangle inequality), whose
  // root mean square is √Σu_i²: that bound replaces the series when smaller.
  const double bound = u.norm();
  if (bound > 0.0 && first2 + s2 > bound * bound) {
    b.add(type_b_normal("reference " + quantity + " (bound: an offset b moves the RMS by at most |b|)", bound, 1.0));
    return;
  }
  for (int i = 0; i < 3; ++i)
    if (u[i] > 0.0) b.add(type_b_normal("reference " + quantity + " " + kAxisName[in.quantity][i], u[i], c[i]));
  if (s2 > 0.0) b.add(type_b_normal("reference " + quantity + " (second order)", std::sqrt(s2), 1.0));
}

/// Time-tag and lever-arm terms of a position δ_S.
void add_time_and_lever_terms(UncertaintyBudget& b, const DeviationInputs& in) {
  if (in.time_tag_s > 0.0) {
    double ev = 0.0, v2 = 0.0;
    for (int i = 0; i < 3; ++i)
      if (in.axis[i]) ev += in.mean_error_velocity[i], v2 += in.mean_velocity_sq[i];
    const double c = -ev / in.delta;  // ∂δ/∂τ
    const double second = std::max(0.0, v2 - c * c) / in.delta;  // ∂²δ/∂τ²
    const double u2 = second * in.time_tag_s * in.time_tag_s / std::sqrt(2.0);
    // As for the reference: a time-tag error τ moves the error by −v·τ, so the RMS
    // by at most √mean(v²)·|τ|.
    const double bound = std::sqrt(v2) * in.time_tag_s;
    if (c * c * in.time_tag_s * in.time_tag_s + u2 * u2 > bound * bound) {
      b.add(type_b_normal("time tags (bound: the RMS moves by at most √mean(v²)·|τ|)", bound, 1.0));
    } else {
      b.add(type_b_normal("time tags", in.time_tag_s, c));
      if (u2 > 0.0) b.add(type_b_normal("time tags (second order)", u2, 1.0));
    }
  }
  if (in.lever_arm_m > 0.0) b.add(type_b_normal("lever arm (bound, 3 components)", std::sqrt(3.0) * in.lever_arm_m, 1.0));
}

UncertaintyBudget deviation_budget(const DeviationInputs& in, const std::vector<Block>& blocks) {
  UncertaintyBudget b;
  if (!(in.delta > 0.0)) return b;
  // Type A by batch means of the blocks' mean squares.
  std::vector<double> ms;
  ms.reserve(blocks.size());
  for (const Block& blk : blocks) {
    if (blk.n == 0) continue;
    double sq = 0.0;
    for (int i = 0; i < 3; ++i)
      if (in.axis[i]) sq += blk.sq[3 * in.quantity + i];
    ms.push_back(sq / static_cast<double>(blk.n));
  }
  if (ms.size() >= 2) {
    const auto B = static_cast<double>(ms.size());
    double mean = 0.0;
    for (double x : ms) mean += x;
    mean /= B;
    double ss = 0.0;
    for (double x : ms) ss += (x - mean) * (x - mean);
    const double u_ms = std::sqrt(ss / (B - 1.0) / B);  // u(δ²)
    b.add(type_a("finite record: batch means of " + std::to_string(ms.size()) + " blocks", u_ms, B - 1.0,
                 1.0 / (2.0 * in.delta)));
  }
  add_reference_terms(b, in);
  if (in.quantity == 0) add_time_and_lever_terms(b, in);
  return b;
}

/// Streaming statistics of one run: Welford means and second moments of the
/// nine error components and the reference velocity, the co-moments of
/// position error and reference velocity (time offset), and the horizontal
/// radial errors for the quantiles. One pass, numerically stable.
class RunAccumulator {
 public:
  /// `radial` has room for every epoch to be added; `terminal_epochs` is the size
  /// of the terminal record, whose indices are cut into `batches` blocks.
  RunAccumulator(double* radial, std::size_t terminal_epochs, std::size_t batches)
      : radial_(radial), terminal_epochs_(std::max<std::size_t>(terminal_epochs, 1)) {
    if (batches < 2) throw std::invalid_argument("record comparison: batches must be >= 2, got " + std::to_string(batches));
    blocks_.resize(batches);
  }

  std::size_t count() const { return n_; }

  /// Appends the statistics of `later`, which holds epochs that follow this one's
  /// and whose radial errors lie at or after radial() + count() (they are moved
  /// down to follow this one's). Means and moments by Chan, Golub & LeVeque's
  /// pairwise update.
  void merge(const RunAccumulator& later) {
    if (later.n_ == 0) return;
    std::memmove(radial_ + n_, later.radial_, later.n_ * sizeof(double));
    if (n_ == 0) first_t_ = later.first_t_;
    last_t_ = later.last_t_;
    const auto na = static_cast<double>(n_), nb = static_cast<double>(later.n_);
    const double n = na + nb, w = na * nb / n;
    double d[kComponents];
    for (int k = 0; k < kComponents; ++k) {
      d[k] = later.mean_[k] - mean_[k];
      mean_[k] += d[k] * (nb / n);
      m2_[k] += later.m2_[k] + d[k] * d[k] * w;
    }
    for (int a = 0; a < 3; ++a) co_[a] += later.co_[a] + d[kRefVel + a] * d[kPos + a] * w;
    speed_sum_ += later.speed_sum_;
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      blocks_[b].n += later.blocks_[b].n;
      for (int q = 0; q < 9; ++q) blocks_[b].sq[q] += later.blocks_[b].sq[q];
    }
    n_ += later.n_;
  }

  void add(const AlignedEpoch& e) {
    // Block b holds the terminal indices i with b·T ≤ i·B < (b + 1)·T (indices come in order).
    const std::size_t iB = e.terminal_index * blocks_.size();
    while (block_ + 1 < blocks_.size() && iB >= (block_ + 1) * terminal_epochs_) ++block_;
    Block& blk = blocks_[block_];
    ++blk.n;
    for (int i = 0; i < 3; ++i) {
      blk.sq[i] += e.position_error_enu_m[i] * e.position_error_enu_m[i];
      blk.sq[3 + i] += e.velocity_error_enu_mps[i] * e.velocity_error_enu_mps[i];
      blk.sq[6 + i] += e.attitude_error_rad[i] * e.attitude_error_rad[i];
    }
    if (n_ == 0) first_t_ = e.t;
    last_t_ = e.t;
    ++n_;
    const double inv = 1.0 / static_cast<double>(n_);
    const double x[kComponents] = {e.position_error_enu_m.x(),       e.position_error_enu_m.y(),
                                   e.position_error_enu_m.z(),       e.velocity_error_enu_mps.x(),
                                   e.velocity_error_enu_mps.y(),     e.velocity_error_enu_mps.z(),
                                   e.attitude_error_rad.x(),         e.attitude_error_rad.y(),
                                   e.attitude_error_rad.z(),         e.reference_velocity_enu_mps.x(),
                                   e.reference_velocity_enu_mps.y(), e.reference_velocity_enu_mps.z()};
    double d_old[kComponents];
    for (int k = 0; k < kComponents; ++k) {
      d_old[k] = x[k] - mean_[k];
      mean_[k] += d_old[k] * inv;
      m2_[k] += d_old[k] * (x[k] - mean_[k]);
    }
    for (int a = 0; a < 3; ++a) co_[a] += d_old[kRefVel + a] * (x[kPos + a] - mean_[kPos + a]);
    // (not std::hypot: it costs more than the rest of the update; these values
    // are metres and m/s, far from overflow)
    radial_[n_ - 1] = std::sqrt(x[kPos] * x[kPos] + x[kPos + 1] * x[kPos + 1]);
    speed_sum_ += std::sqrt(x[kRefVel] * x[kRefVel] + x[kRefVel + 1] * x[kRefVel + 1]);
  }

  NavRunResult finish(const AlignedRecord& a) {
    if (n_ < 2)
      throw std::invalid_argument("record comparison: need at least 2 aligned epochs for the statistics, got " +
                                  std::to_string(n_));
    NavRunResult r;
    r.epochs = n_;
    r.error_frame = a.error_frame;
    r.dropped_outside = a.dropped_outside;
    r.dropped_gap = a.dropped_gap;
    r.dropped_no_solution = a.dropped_no_solution;
    r.first_t = first_t_;
    r.last_t = last_t_;
    r.has_position = a.position;
    r.has_velocity = a.velocity;
    r.has_attitude = a.attitude;
    const auto n = static_cast<double>(n_);
    r.reference_speed_mean_mps = speed_sum_ / n;
    if (a.position) {
      auto& p = r.position;
      p.east = stats(kPos);
      p.north = stats(kPos + 1);
      p.up = stats(kPos + 2);
      const double h2 = p.east.rms * p.east.rms + p.north.rms * p.north.rms;
      p.deviation_m = std::sqrt(h2 + p.up.rms * p.up.rms);
      p.horizontal_rms_m = std::sqrt(h2);
      p.vertical_rms_m = p.up.rms;
      p.horizontal_std_m = std::hypot(p.east.std, p.north.std);
      p.vertical_std_m = p.up.std;
      const auto [q50, q95] = median_and_p95(radial_, n_);
      p.cep50_m = q50;
      p.r95_m = q95;
      DeviationInputs in = inputs(a, 0);
      // mean(e_i·v_i) = cov + ē_i·v̄_i; mean(v_i²) = v̄_i² + var.
      for (int ax = 0; ax < 3; ++ax) {
        in.mean_error_velocity[ax] = co_[ax] / n + mean_[kPos + ax] * mean_[kRefVel + ax];
        in.mean_velocity_sq[ax] = mean_[kRefVel + ax] * mean_[kRefVel + ax] + m2_[kRefVel + ax] / n;
      }
      in.time_tag_s = a.reference_uncertainty.time_tag_s;
      in.lever_arm_m = a.reference_uncertainty.lever_arm_m;
      p.budget = budget_over(in, {true, true, true}, p.deviation_m);
      p.horizontal_budget = budget_over(in, {true, true, false}, p.horizontal_rms_m);
      p.vertical_budget = budget_over(in, {false, false, true}, p.vertical_rms_m);
      p.east.rms_budget = budget_over(in, {true, false, false}, p.east.rms);
      p.north.rms_budget = budget_over(in, {false, true, false}, p.north.rms);
      p.up.rms_budget = budget_over(in, {false, false, true}, p.up.rms);
      // Time offset: Δp_i = b + v_i·δ by least squares over all three axes.
      const double sxx = m2_[kRefVel] + m2_[kRefVel + 1] + m2_[kRefVel + 2];
      const double sxy = co_[0] + co_[1] + co_[2];
      const double syy = m2_[kPos] + m2_[kPos + 1] + m2_[kPos + 2];
      auto& to = r.time_offset;
      const double thr = a.time_offset_min_velocity_variation_mps;
      if (sxx > 0.0 && sxx / n >= thr * thr) {
        to.observable = true;
        to.offset_s = sxy / sxx;
        const double ss = std::max(0.0, syy - sxy * to.offset_s);
        const double dof = 3.0 * n - 4.0;  // three intercepts and one slope
        to.u_s = std::sqrt(ss / dof / sxx);
      } else {
        to.offset_s = to.u_s = kNaN;
      }
    } else {
      r.time_offset.offset_s = r.time_offset.u_s = kNaN;
    }
    if (a.velocity) {
      auto& v = r.velocity;
      v.east = stats(kVel);
      v.north = stats(kVel + 1);
      v.up = stats(kVel + 2);
      const double mean_sq = v.east.rms * v.east.rms + v.north.rms * v.north.rms + v.up.rms * v.up.rms;
      v.deviation_mps = std::sqrt(mean_sq);
      v.deviation_literal = std::sqrt(mean_sq * n);  // the draft's (7) without 1/n
      v.literal_flagged = true;
      const DeviationInputs in = inputs(a, 1);
      v.budget = budget_over(in, {true, true, true}, v.deviation_mps);
      v.east.rms_budget = budget_over(in, {true, false, false}, v.east.rms);
      v.north.rms_budget = budget_over(in, {false, true, false}, v.north.rms);
      v.up.rms_budget = budget_over(in, {false, false, true}, v.up.rms);
    }
    if (a.attitude) {
      auto& t = r.attitude;
      t.heading = stats(kAtt);
      t.pitch = stats(kAtt + 1);
      t.roll = stats(kAtt + 2);
      t.deviation_rad =
          std::sqrt(t.heading.rms * t.heading.rms + t.pitch.rms * t.pitch.rms + t.roll.rms * t.roll.rms);
      const DeviationInputs in = inputs(a, 2);
      t.budget = budget_over(in, {true, true, true}, t.deviation_rad);
      t.heading.rms_budget = budget_over(in, {true, false, false}, t.heading.rms);
      t.pitch.rms_budget = budget_over(in, {false, true, false}, t.pitch.rms);
      t.roll.rms_budget = budget_over(in, {false, false, true}, t.roll.rms);
    }
    return r;
  }

 private:
  static constexpr int kPos = 0, kVel = 3, kAtt = 6, kRefVel = 9, kComponents = 12;

  Eigen::Vector3d mean3(int k) const { return {mean_[k], mean_[k + 1], mean_[k + 2]}; }

  /// The budget inputs of quantity q (0 position, 1 velocity, 2 attitude), all axes.
  DeviationInputs inputs(const AlignedRecord& a, int q) const {
    DeviationInputs in;
    in.quantity = q;
    in.mean = mean3(3 * q);
    const NavReferenceUncertainty& u = a.reference_uncertainty;
    in.u_reference = q == 0 ? u.position_enu_m : q == 1 ? u.velocity_enu_mps : u.attitude_rad;
    return in;
  }
  /// The budget of the RMS `delta` over the axes `axes`.
  UncertaintyBudget budget_over(DeviationInputs in, std::array<bool, 3> axes, double delta) const {
    for (int i = 0; i < 3; ++i) in.axis[i] = axes[static_cast<std::size_t>(i)];
    in.delta = delta;
    return deviation_budget(in, blocks_);
  }

  AxisStats stats(int k) const {
    const auto n = static_cast<double>(n_);
    AxisStats s;
    s.mean = mean_[k];
    s.std = std::sqrt(m2_[k] / (n - 1.0));
    s.rms = std::sqrt(mean_[k] * mean_[k] + m2_[k] / n);  // Σx²/n = x̄² + M2/n
    return s;
  }

  std::size_t n_ = 0;
  GpsTimeNs first_t_ = 0, last_t_ = 0;
  double mean_[kComponents] = {};
  double m2_[kComponents] = {};
  double co_[3] = {};
  double speed_sum_ = 0.0;
  double* radial_;
  std::size_t terminal_epochs_;
  std::vector<Block> blocks_;
  std::size_t block_ = 0;
};

}  // namespace

namespace {

std::size_t piece_count(std::size_t terminal_epochs) {
  return std::max<std::size_t>(1, (terminal_epochs + kPieceEpochs - 1) / kPieceEpochs);
}

/// One terminal record being compared piece by piece.
struct RunWork {
  std::span<const NavEpoch> terminal;
  detail::LargeBuffer<double> radial;
  std::vector<RunAccumulator> acc;
  std::vector<AlignedRecord> summary;
  std::vector<std::size_t> aligned;
  std::vector<std::exception_ptr> error;

  RunWork(std::span<const NavEpoch> t, std::size_t batches) : terminal(t), radial(t.size()) {
    const std::size_t P = piece_count(t.size());
    for (std::size_t p = 0; p < P; ++p) acc.emplace_back(radial.data() + p * kPieceEpochs, t.size(), batches);
    summary.resize(P);
    aligned.assign(P, 0);
    error.resize(P);
  }

  void run_piece(std::size_t p, const PreparedReference& prep, const NavCompareOptions& o) {
    try {
      const std::size_t i0 = p * kPieceEpochs, i1 = std::min(terminal.size(), i0 + kPieceEpochs);
      // A copy of this thread's own (with its own block storage): the pieces'
      // accumulators lie side by side, and updating them in place from several
      // threads would share cache lines at every epoch.
      RunAccumulator a = acc[p];
      AlignedRecord sum;
      aligned[p] = align_visit(terminal, i0, i1, prep, o, sum, [&a](const AlignedEpoch& e) { a.add(e); });
      acc[p] = std::move(a);
      summary[p] = std::move(sum);
    } catch (...) {
      error[p] = std::current_exception();
    }
  }

  /// The first piece's error (the one a sequential pass would meet first), or the
  /// merged result.
  NavRunResult finish(const PreparedReference& prep, const NavCompareOptions& o) {
    for (const auto& e : error)
      if (e) std::rethrow_exception(e);
    AlignedRecord total = summary.front();
    std::size_t n = aligned.front();
    for (std::size_t p = 1; p < acc.size(); ++p) {
      total.dropped_outside += summary[p].dropped_outside;
      total.dropped_gap += summary[p].dropped_gap;
      total.dropped_no_solution += summary[p].dropped_no_solution;
      n += aligned[p];
      acc.front().merge(acc[p]);
    }
    require_aligned(n, total, o, prep.rec);
    return acc.front().finish(total);
  }
};

/// Compares every terminal against the prepared reference, all pieces of all runs
/// shared out over the threads. Throws the first run's error, prefixed with its
/// number when `name_runs`.
std::vector<NavRunResult> compare_prepared(std::span<const std::span<const NavEpoch>> terminals,
                                           const PreparedReference& prep, const NavCompareOptions& o, bool name_runs) {
  std::vector<RunWork> work;
  work.reserve(terminals.size());
  std::vector<std::pair<std::size_t, std::size_t>> tasks;
  for (std::size_t r = 0; r < terminals.size(); ++r) {
    work.emplace_back(terminals[r], o.batches);
    for (std::size_t p = 0; p < work.back().acc.size(); ++p) tasks.emplace_back(r, p);
  }
  parallel_for(tasks.size(), thread_count(o.threads, tasks.size()),
               [&](std::size_t k) { work[tasks[k].first].run_piece(tasks[k].second, prep, o); });
  // Merging and the quantiles, run by run, also shared out.
  std::vector<NavRunResult> results(work.size());
  std::vector<std::exception_ptr> errors(work.size());
  parallel_for(work.size(), thread_count(o.threads, work.size()), [&](std::size_t r) {
    try {
      results[r] = work[r].finish(prep, o);
    } catch (...) {
      errors[r] = std::current_exception();
    }
  });
  for (std::size_t r = 0; r < work.size(); ++r) {
    if (!errors[r]) continue;
    if (!name_runs) std::rethrow_exception(errors[r]);
    try {
      std::rethrow_exception(errors[r]);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("run " + std::to_string(r + 1) + ": " + e.what());
    }
  }
  return results;
}

}  // namespace

NavRunResult evaluate_run(const AlignedRecord& a) {
  // The pieces of compare_run (by terminal index), so that both give the same numbers.
  if (a.batches < 2) throw std::invalid_argument("record comparison: batches must be >= 2, got " + std::to_string(a.batches));
  detail::LargeBuffer<double> radial(a.epochs.size());
  std::vector<RunAccumulator> acc;
  std::size_t piece = 0;
  for (std::size_t k = 0; k < a.epochs.size(); ++k) {
    const AlignedEpoch& e = a.epochs[k];
    if (acc.empty() || e.terminal_index / kPieceEpochs != piece) {
      piece = e.terminal_index / kPieceEpochs;
      acc.emplace_back(radial.data() + k, a.terminal_epochs, a.batches);
    }
    acc.back().add(e);
  }
  if (acc.empty()) acc.emplace_back(radial.data(), a.terminal_epochs, a.batches);
  for (std::size_t p = 1; p < acc.size(); ++p) acc.front().merge(acc[p]);
  return acc.front().finish(a);
}

NavRunResult compare_run(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                         const NavCompareOptions& options) {
  check_options(options);
  if (terminal.empty()) throw std::invalid_argument("terminal record is empty");
  const auto [t0, t1] = terminal_span(terminal, options);
  const PreparedReference prep = prepare_reference(reference, options, t0, t1, options.threads);
  const std::span<const NavEpoch> one[1] = {terminal};
  return compare_prepared(one, prep, options, false).front();
}

std::vector<NavRunResult> compare_runs(std::span<const std::span<const NavEpoch>> terminals,
                                       std::span<const NavEpoch> reference, const NavCompareOptions& options) {
  check_options(options);
  if (terminals.empty()) throw std::invalid_argument("record comparison: no terminal record given");
  GpsTimeNs t_min = std::numeric_limits<GpsTimeNs>::max(), t_max = std::numeric_limits<GpsTimeNs>::min();
  for (std::size_t k = 0; k < terminals.size(); ++k) {
    if (terminals[k].empty())
      throw std::invalid_argument("run " + std::to_string(k + 1) + ": terminal record is empty");
    const auto [a, b] = terminal_span(terminals[k], options);
    t_min = std::min(t_min, a);
    t_max = std::max(t_max, b);
  }
  const PreparedReference prep = prepare_reference(reference, options, t_min, t_max, options.threads);
  return compare_prepared(terminals, prep, options, true);
}

// ---------------------------------------------------------------------------
// Precision across runs

NavPrecision precision_across_runs(std::span<const NavRunResult> runs) {
  if (runs.size() < 2)
    throw std::invalid_argument("precision across runs: need at least 2 runs (the specification asks for 3), got " +
                                std::to_string(runs.size()));
  NavPrecision p;
  p.runs = runs.size();
  p.has_position = p.has_velocity = p.has_attitude = true;
  for (const auto& r : runs) {
    p.has_position = p.has_position && r.has_position;
    p.has_velocity = p.has_velocity && r.has_velocity;
    p.has_attitude = p.has_attitude && r.has_attitude;
  }
  const auto k = static_cast<double>(runs.size());
  auto spread = [&](auto mean_of) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (const auto& r : runs) m += mean_of(r);
    m /= k;
    Eigen::Vector3d ss = Eigen::Vector3d::Zero();
    for (const auto& r : runs) ss += (mean_of(r) - m).cwiseAbs2();
    return Eigen::Vector3d((ss / (k - 1.0)).cwiseSqrt());
  };
  // Type A budget of σ = √Σs_x² (record_compare.hpp).
  const double nu = k - 1.0;
  auto precision_budget = [nu](const Eigen::Vector3d& s_axis, const char* what) {
    UncertaintyBudget b;
    const double sigma = s_axis.norm();
    if (!(sigma > 0.0)) return b;
    const Eigen::Vector3d s2 = s_axis.cwiseAbs2();
    const double u_var = std::sqrt(2.0 * s2.cwiseAbs2().sum() / nu);  // u(σ²)
    const double nu_ws = s2.sum() * s2.sum() / (s2.cwiseAbs2().sum() / nu);
    b.add(type_a(std::string("repeatability of the ") + what + " run means", u_var, nu_ws, 1.0 / (2.0 * sigma)));
    return b;
  };
  if (p.has_position) {
    p.position_axis_m = spread([](const NavRunResult& r) {
      return Eigen::Vector3d(r.position.east.mean, r.position.north.mean, r.position.up.mean);
    });
    p.position_m = p.position_axis_m.norm();
    p.horizontal_m = p.position_axis_m.head<2>().norm();
    p.vertical_m = p.position_axis_m.z();
    p.position_budget = precision_budget(p.position_axis_m, "position");
  }
  if (p.has_velocity) {
    p.velocity_axis_mps = spread([](const NavRunResult& r) {
      return Eigen::Vector3d(r.velocity.east.mean, r.velocity.north.mean, r.velocity.up.mean);
    });
    p.velocity_mps = p.velocity_axis_mps.norm();
    p.velocity_budget = precision_budget(p.velocity_axis_mps, "velocity");
  }
  if (p.has_attitude) {
    p.attitude_axis_rad = spread([](const NavRunResult& r) {
      return Eigen::Vector3d(r.attitude.heading.mean, r.attitude.pitch.mean, r.attitude.roll.mean);
    });
    p.attitude_rad = p.attitude_axis_rad.norm();
    p.attitude_budget = precision_budget(p.attitude_axis_rad, "attitude");
  }
  return p;
}

// ---------------------------------------------------------------------------
// Outage hold

GpsTimeNs find_outage_cut(std::span<const NavEpoch> terminal) {
  bool aided = false;
  for (const auto& e : terminal) {
    if (e.solution == NavSolution::InertialOnly) {
      if (aided) return e.t;
    } else if (e.solution != NavSolution::None) {
      aided = true;
    }
  }
  throw std::invalid_argument("outage hold: the terminal record has no InertialOnly epoch after an aided one, so the "
                              "GNSS cut cannot be found; give the cut time (OutageOptions::cut_t)");
}

OutageHold outage_hold(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                       const OutageOptions& outage, const NavCompareOptions& options) {
  if (!(outage.max_terminal_gap_s > 0.0) || !std::isfinite(outage.max_terminal_gap_s))
    throw std::invalid_argument("outage hold: max_terminal_gap_s must be finite and > 0");
  for (double T : outage.after_s)
    if (!(T > 0.0) || !std::isfinite(T))
      throw std::invalid_argument("outage hold: every hold time must be finite and > 0 s, got " + std::to_string(T));
  OutageHold h;
  h.cut_detected = !outage.cut_t.has_value();
  h.cut_t = outage.cut_t ? *outage.cut_t : find_outage_cut(terminal);
  const AlignedRecord a = align_records(terminal, reference, options);
  h.error_frame = a.error_frame;
  if (!a.position)
    throw std::invalid_argument("outage hold: both records must carry position");
  const auto offset_ns = static_cast<GpsTimeNs>(std::llround(options.terminal_time_offset_s * 1e9));
  const GpsTimeNs cut = h.cut_t + offset_ns;
  const auto& ep = a.epochs;
  if (cut < ep.front().t || cut > ep.back().t)
    throw std::invalid_argument("outage hold: the cut at " + time_text(h.cut_t) + " lies outside the aligned span [" +
                                time_text(ep.front().t - offset_ns) + ", " + time_text(ep.back().t - offset_ns) + "]");
  const auto max_gap_ns = static_cast<GpsTimeNs>(std::llround(outage.max_terminal_gap_s * 1e9));
  auto by_time = [](const AlignedEpoch& e, GpsTimeNs t) { return e.t < t; };
  const auto first_in = std::lower_bound(ep.begin(), ep.end(), cut, by_time);
  for (double T : outage.after_s) {
    OutageHoldPoint hp;
    hp.after_s = T;
    const GpsTimeNs target = cut + static_cast<GpsTimeNs>(std::llround(T * 1e9));
    const auto it = std::lower_bound(ep.begin(), ep.end(), target, by_time);
    Eigen::Vector3d v_ref = Eigen::Vector3d::Zero();
    if (it != ep.end() && it->t == target) {
      hp.available = true;
      hp.error_enu_m = it->position_error_enu_m;
      v_ref = it->reference_velocity_enu_mps;
    } else if (it != ep.end() && it != ep.begin() && it->t - std::prev(it)->t <= max_gap_ns) {
      const auto& b = *it;
      const auto& pa = *std::prev(it);
      const double f = static_cast<double>(target - pa.t) / static_cast<double>(b.t - pa.t);
      hp.available = true;
      hp.error_enu_m = pa.position_error_enu_m + f * (b.position_error_enu_m - pa.position_error_enu_m);
      v_ref = pa.reference_velocity_enu_mps + f * (b.reference_velocity_enu_mps - pa.reference_velocity_enu_mps);
    }
    if (!hp.available) {
      hp.error_enu_m.setConstant(kNaN);
      hp.error_3d_m = hp.horizontal_m = hp.vertical_m = hp.rms_3d_m = hp.max_3d_m = kNaN;
      h.hold.push_back(hp);
      continue;
    }
    hp.error_3d_m = hp.error_enu_m.norm();
    if (hp.error_3d_m > 0.0) {
      // One epoch: δ = |e|, ē = e, mean(e·v) = e·v (record_compare.hpp).
      const NavReferenceUncertainty& u = options.reference_uncertainty;
      DeviationInputs in;
      in.delta = hp.error_3d_m;
      in.mean = hp.error_enu_m;
      in.u_reference = u.position_enu_m;
      in.time_tag_s = u.time_tag_s;
      in.mean_error_velocity = hp.error_enu_m.cwiseProduct(v_ref);
      in.mean_velocity_sq = v_ref.cwiseAbs2();
      in.lever_arm_m = u.lever_arm_m;
      add_reference_terms(hp.budget, in);
      add_time_and_lever_terms(hp.budget, in);
    }
    hp.horizontal_m = hp.error_enu_m.head<2>().norm();
    hp.vertical_m = std::abs(hp.error_enu_m.z());
    // The horizontal and vertical errors: the same terms over their axes only.
    const auto split_budget = [&](double delta, bool e, bool n, bool up) {
      UncertaintyBudget b;
      if (!(delta > 0.0)) return b;
      const NavReferenceUncertainty& u = options.reference_uncertainty;
      DeviationInputs in;
      in.delta = delta;
      in.axis[0] = e;
      in.axis[1] = n;
      in.axis[2] = up;
      in.mean = hp.error_enu_m;
      in.u_reference = u.position_enu_m;
      in.time_tag_s = u.time_tag_s;
      in.mean_error_velocity = hp.error_enu_m.cwiseProduct(v_ref);
      in.mean_velocity_sq = v_ref.cwiseAbs2();
      in.lever_arm_m = u.lever_arm_m;
      add_reference_terms(b, in);
      add_time_and_lever_terms(b, in);
      return b;
    };
    hp.horizontal_budget = split_budget(hp.horizontal_m, true, true, false);
    hp.vertical_budget = split_budget(hp.vertical_m, false, false, true);
    double sq = 0.0, mx = 0.0;
    for (auto e = first_in; e != ep.end() && e->t <= target; ++e) {
      const double d2 = e->position_error_enu_m.squaredNorm();
      sq += d2;
      mx = std::max(mx, d2);
      ++hp.epochs;
    }
    hp.rms_3d_m = hp.epochs > 0 ? std::sqrt(sq / static_cast<double>(hp.epochs)) : hp.error_3d_m;
    hp.max_3d_m = std::max(std::sqrt(mx), hp.error_3d_m);
    h.hold.push_back(hp);
  }
  return h;
}

// ---------------------------------------------------------------------------
// Road test

RoadTestResult road_test(std::span<const NavEpoch> terminal, std::span<const NavEpoch> reference,
                         const RoadTestOptions& options) {
  NavCompareOptions o = options.compare;
  if (options.station) {
    o.origin = options.station;
  } else if (!reference.empty()) {
    o.origin = EnuOrigin{reference.front().lat_rad, reference.front().lon_rad, reference.front().height_m};
  }
  RoadTestResult r;
  r.run = compare_run(terminal, reference, o);
  r.station = *o.origin;
  r.position_deviation_m = r.run.position.deviation_m;
  r.attitude_deviation_rad = r.run.attitude.deviation_rad;
  r.points = r.run.epochs;
  r.few_points_warning = r.points < options.suggested_min_points;
  r.mean_speed_mps = r.run.reference_speed_mean_mps;
  r.low_speed_warning = r.mean_speed_mps < options.suggested_min_speed_mps;
  return r;
}

}  // namespace navcal::core
