#pragma once
// Frames and attitude: navcal's one statement of the conventions (SPEC Appendix C).
//
// Navigation frame n: local ENU — x east, y north, z up along the WGS-84 ellipsoid
//   normal at the current position.
// Body frame b: x forward (the direction the heading angle measures),
//   y left, z up (right-handed: x × y = z). A level vehicle at heading 0 has
//   x north, y west, z up; at heading 90° x east, y north, z up. With z up a
//   level accelerometer reads +g on z, as the turntable procedures (orientation.hpp,
//   "+z": X east, Y north) and terminals' $GTIMU output (z ≈ +1 g) expect.
// Euler angles, applied in the order heading → pitch → roll (SPEC "Frames"):
//   heading ψ: angle of body x from true north, positive toward east
//              (clockwise seen from above), reported in [0, 2π);
//   pitch θ:   positive nose up, (−π/2, π/2);
//   roll φ:    positive right side down, reported in (−π, π].
//   With R_x, R_y, R_z the right-handed elementary rotations,
//       C_b_n = R_z(π/2 − ψ) · R_y(−θ) · R_x(φ),         v_n = C_b_n · v_b.
//   (Nose up is a negative rotation about y-left, a right turn a negative
//   rotation about z-up; right side down is a positive rotation about x-forward.)
// Quaternions: q_b_n is the unit quaternion of C_b_n (Eigen's Hamilton
//   convention, v_n = q_b_n * v_b).
//
// The draft's (C.1) is the NED-style matrix C_ned_frd(ψ, θ, φ) = R_z(ψ)R_y(θ)R_x(φ)
// for a body frame x forward, y right, z down (its prose measures roll by body y
// against east, i.e. y right) and a north-east-down navigation frame. The angles
// mean the same thing in both; only the axes differ:
//       C_b_n = T_enu_ned · C_(C.1) · T_frd_flu,
//   T_enu_ned = [[0,1,0],[1,0,0],[0,0,−1]],  T_frd_flu = diag(1, −1, −1).
// Convert at the edges (draft_c1_matrix, from_draft_c1_matrix, frd_from_flu)
// and nowhere else.
//
// Geodesy: WGS-84 throughout. Geodetic ↔ ECEF and geodetic ↔ local ENU go
// through GeographicLib (Geocentric, LocalCartesian) inside frames.cpp.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>

namespace GeographicLib {
class LocalCartesian;
}

namespace navcal::core {

/// Euler angles per the convention above [rad].
struct EulerAngles {
  double heading_rad = 0.0;
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
};

/// Angle wrapped into [0, 2π) (headings).
double wrap_two_pi(double angle_rad);
/// Angle wrapped into (−π, π] (rolls, longitudes).
double wrap_pi(double angle_rad);

/// C_b_n from Euler angles (any finite values; pitch need not be inside ±π/2).
Eigen::Matrix3d C_b_n_from_euler(const EulerAngles& e);
/// Euler angles from a rotation matrix C_b_n (orthonormal, det +1).
/// Heading in [0, 2π), pitch in [−π/2, π/2], roll in (−π, π]. At pitch ±π/2
/// heading and roll are not separable: roll is returned as 0 and the whole
/// rotation about the vertical goes into heading.
EulerAngles euler_from_C_b_n(const Eigen::Matrix3d& C_b_n);

Eigen::Quaterniond q_b_n_from_euler(const EulerAngles& e);
EulerAngles euler_from_q_b_n(const Eigen::Quaterniond& q_b_n);

/// The draft's (C.1) matrix (NED navigation frame, body x forward, y right,
/// z down) for the same angles, written out term by term as printed.
Eigen::Matrix3d draft_c1_matrix(double psi_rad, double theta_rad, double phi_rad);
/// navcal's C_b_n from a (C.1)-convention matrix, and back.
Eigen::Matrix3d C_b_n_from_draft_c1(const Eigen::Matrix3d& C_ned_frd);
Eigen::Matrix3d draft_c1_from_C_b_n(const Eigen::Matrix3d& C_b_n);
/// A body vector in navcal's (forward, left, up) axes → (forward, right, down)
/// axes, e.g. for a terminal whose IMU axes are FRD. The map is its own inverse.
Eigen::Vector3d frd_from_flu(const Eigen::Vector3d& v_flu);

/// Skew-symmetric matrix [v×], so that [v×]·w = v × w.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);
/// Unit quaternion of the rotation vector `rotation_rad` (axis·angle).
Eigen::Quaterniond quaternion_from_rotation_vector(const Eigen::Vector3d& rotation_rad);

// ---------------------------------------------------------------------------
// WGS-84 geodesy

struct Geodetic {
  double lat_rad = 0.0;   ///< geodetic latitude, [−π/2, π/2]
  double lon_rad = 0.0;   ///< longitude, (−π, π]
  double height_m = 0.0;  ///< height above the ellipsoid
};

/// WGS-84 semi-major axis a [m] and first eccentricity squared e².
double wgs84_a_m();
double wgs84_e2();

/// Radii of curvature at latitude φ [m]: meridian M = a(1−e²)/(1−e²sin²φ)^{3/2},
/// prime vertical N = a/√(1−e²sin²φ).
struct RadiiOfCurvature {
  double meridian_m;
  double prime_vertical_m;
};
RadiiOfCurvature radii_of_curvature(double lat_rad);

// Earth rate ω_ie in ENU: earth_rate_enu_radps (earth.hpp), used as is.
/// Transport rate ω_en in ENU [rad/s] for ground velocity v_enu at (φ, h):
/// (−v_N/(M+h), v_E/(N+h), v_E·tanφ/(N+h)). Undefined at the poles.
Eigen::Vector3d omega_en_n_radps(double lat_rad, double height_m, const Eigen::Vector3d& v_enu_mps);
/// Rates of the geodetic coordinates for ground velocity v_enu:
/// (dφ/dt, dλ/dt, dh/dt) = (v_N/(M+h), v_E/((N+h)cosφ), v_U).
Eigen::Vector3d geodetic_rates(double lat_rad, double height_m, const Eigen::Vector3d& v_enu_mps);
/// Normal gravity vector in ENU [m/s²]: (0, 0, −g) with g = normal_gravity_mps2
/// (earth.hpp), i.e. taken along the ellipsoid normal. The IMU synthesis and the
/// strapdown both use this model, so they are exactly consistent.
Eigen::Vector3d gravity_n_mps2(double lat_rad, double height_m);

/// normal_gravity_mps2 for a slowly moving point, cheaply: a first-order Taylor
/// expansion about an anchor, re-anchored (three exact evaluations each way) whenever
/// the point moves more than the spans away. With the default spans (1e-5 rad
/// ≈ 64 m in latitude, 10 m in height) the second-order remainder is below
/// ½(0.11·(1e-5)² + 1.5e-12·10² + 2·4e-8·1e-5·10) ≈ 1e-10 m/s² (|∂²g/∂φ²| ≲ 0.11 m/s²,
/// ∂²g/∂h² ≈ 6g/R² ≈ 1.5e-12 s⁻²·m⁻¹, |∂²g/∂φ∂h| ≲ 4e-8 s⁻²). Range checks and
/// throws as normal_gravity_mps2. Not thread-safe (it caches); one per user.
class NormalGravityCache {
 public:
  explicit NormalGravityCache(double lat_span_rad = 1e-5, double height_span_m = 10.0);
  double operator()(double lat_rad, double height_m);
  /// Number of anchors so far (for tests and tuning).
  long anchors() const { return anchors_; }

 private:
  void anchor(double lat_rad, double height_m);
  double lat_span_, height_span_;
  bool valid_ = false;
  double lat0_ = 0.0, h0_ = 0.0, g0_ = 0.0, dg_dlat_ = 0.0, dg_dh_ = 0.0;
  long anchors_ = 0;
};

/// Geodetic ↔ earth-centred earth-fixed [m] (GeographicLib::Geocentric::WGS84).
Eigen::Vector3d ecef_from_geodetic(const Geodetic& g);
Geodetic geodetic_from_ecef(const Eigen::Vector3d& ecef_m);
/// Rotation from local ENU at (φ, λ) to ECEF: columns are east, north, up.
Eigen::Matrix3d C_enu_ecef(double lat_rad, double lon_rad);

/// Station-centred local ENU frame with a fixed origin (GeographicLib::LocalCartesian).
/// Immutable after construction; copies share the (immutable) implementation.
class LocalEnu {
 public:
  /// Throws std::invalid_argument for a non-finite origin or |lat| > π/2.
  explicit LocalEnu(const Geodetic& origin);
  const Geodetic& origin() const { return origin_; }
  /// ENU coordinates [m] of a geodetic point relative to the origin.
  Eigen::Vector3d enu_from_geodetic(const Geodetic& g) const;
  Geodetic geodetic_from_enu(const Eigen::Vector3d& enu_m) const;

 private:
  Geodetic origin_;
  std::shared_ptr<const GeographicLib::LocalCartesian> impl_;
};

}  // namespace navcal::core
