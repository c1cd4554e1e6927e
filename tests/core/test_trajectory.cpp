// Scenario trajectory generator (SPEC "Simulator scenario (Appendix C)").
#include <gtest/gtest.h>

#include <GeographicLib/Rhumb.hpp>
#include <cmath>
#include <string>

#include "navcal/core/earth.hpp"
#include "navcal/core/frames.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"

using namespace navcal::core;

namespace {

Scenario base(double lat_deg = 34.0, double speed = 0.0, double heading_deg = 0.0) {
  Scenario s;
  s.start = gps_time_from_week_tow(2300, 1000.0);
  s.initial = {deg_to_rad(lat_deg), deg_to_rad(108.0), 400.0, speed, 0.0, 0.0, deg_to_rad(heading_deg)};
  return s;
}

// The draft's example (Appendix C, figure 2), from 10 m/s.
Scenario draft_example() {
  Scenario s = base(34.0, 10.0, 20.0);
  s.segments = {{SegmentType::Accelerate, 100.0, 10.0},
                {SegmentType::Roll, 20.0, deg_to_rad(45.0)},
                {SegmentType::Heading, 30.0, deg_to_rad(90.0)},
                {SegmentType::Pitch, 40.0, deg_to_rad(60.0)}};
  return s;
}

// 15 min of manoeuvres: turns with bank, climbs, accelerations.
Scenario manoeuvres_15min() {
  Scenario s = base(45.0, 20.0, 10.0);
  s.segments = {{SegmentType::Accelerate, 60.0, 30.0},   {SegmentType::Roll, 5.0, deg_to_rad(20.0)},
                {SegmentType::Heading, 60.0, deg_to_rad(180.0)}, {SegmentType::Roll, 5.0, deg_to_rad(-20.0)},
                {SegmentType::Pitch, 10.0, deg_to_rad(10.0)},    {SegmentType::Accelerate, 100.0, 20.0},
                {SegmentType::Pitch, 20.0, deg_to_rad(-20.0)},   {SegmentType::Heading, 120.0, deg_to_rad(-450.0)},
                {SegmentType::Pitch, 10.0, deg_to_rad(10.0)},    {SegmentType::Roll, 30.0, deg_to_rad(750.0)},
                {SegmentType::Accelerate, 180.0, -40.0},         {SegmentType::Heading, 300.0, deg_to_rad(90.0)}};
  return s;
}

void expect_invalid(const Scenario& s, const std::string& a, const std::string& b) {
  try {
    validate(s);
    ADD_FAILURE() << "no exception; expected one naming '" << a << "' and '" << b << "'";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(a), std::string::npos) << m;
    EXPECT_NE(m.find(b), std::string::npos) << m;
  }
}

// Horizontal distance [m] between two geodetic points close together.
double horizontal_m(double lat1, double lon1, double lat2, double lon2) {
  const RadiiOfCurvature r = radii_of_curvature(lat1);
  const double dn = (lat2 - lat1) * r.meridian_m;
  const double de = wrap_pi(lon2 - lon1) * r.prime_vertical_m * std::cos(lat1);
  return std::hypot(dn, de);
}

}  // namespace

TEST(Scenario, ValidateNamesTheSegmentAndField) {
  Scenario s = draft_example();
  EXPECT_NO_THROW(validate(s));

  Scenario p = s;  // pitch reaches 90° at the end of segment 3
  p.segments[3].change = deg_to_rad(90.0);
  expect_invalid(p, "segment 3 (pitch)", "change");
  p = s;
  p.segments.push_back({SegmentType::Pitch, 10.0, deg_to_rad(-150.0)});  // −90° exactly
  expect_invalid(p, "segment 4 (pitch)", "pitch");

  Scenario i = s;
  i.initial.pitch_rad = deg_to_rad(90.0);
  expect_invalid(i, "initial.pitch_rad", "90");
  i = s;
  i.initial.lat_rad = deg_to_rad(91.0);
  expect_invalid(i, "initial.lat_rad", "latitude");
  i = s;
  i.initial.lon_rad = deg_to_rad(181.0);
  expect_invalid(i, "initial.lon_rad", "longitude");
  i = s;
  i.initial.heading_rad = std::nan("");
  expect_invalid(i, "initial.heading_rad", "finite");
  i = s;
  i.initial.speed_mps = -1.0;
  expect_invalid(i, "initial.speed_mps", "speed");

  Scenario d = s;
  d.segments[1].duration_s = 0.0;
  expect_invalid(d, "segment 1 (roll): duration_s", "> 0");
  d = s;
  d.segments[2].duration_s = -5.0;
  expect_invalid(d, "segment 2 (heading): duration_s", "> 0");
  d = s;
  d.segments[0].change = INFINITY;
  expect_invalid(d, "segment 0 (accelerate): change", "finite");
  d = s;
  d.segments.push_back({SegmentType::Accelerate, 10.0, -25.0});  // 20 − 25 < 0
  expect_invalid(d, "segment 4 (accelerate): change", "negative");
  d = s;
  d.segments.clear();
  expect_invalid(d, "no segments", "accelerate");

  EXPECT_THROW(TruthGenerator(s, 0.5), std::invalid_argument);
  EXPECT_THROW(TruthGenerator(s, 2001.0), std::invalid_argument);
  EXPECT_NO_THROW(TruthGenerator(s, 2000.0));
  EXPECT_EQ(parse_segment_type("heading"), SegmentType::Heading);
  EXPECT_EQ(to_string(SegmentType::Accelerate), "accelerate");
  EXPECT_FALSE(parse_segment_type("yaw").has_value());
}

TEST(Scenario, EpochGridAndSegmentEndValues) {
  const Scenario s = draft_example();
  const std::vector<TruthEpoch> t = generate_truth(s, 10.0);
  ASSERT_EQ(t.size(), 1901u);  // 190 s at 10 Hz, both ends included
  EXPECT_EQ(t.size(), truth_epoch_count(s, 10.0));
  EXPECT_EQ(t[0].t, s.start);
  EXPECT_EQ(t[1].t - t[0].t, 100'000'000);
  EXPECT_EQ(t.back().t, s.start + 190 * kNsPerSecond);
  EXPECT_EQ(t[0].interval_s, 0.0);
  EXPECT_NEAR(t[1].interval_s, 0.1, 1e-12);
  EXPECT_DOUBLE_EQ(t[0].lat_rad, s.initial.lat_rad);
  EXPECT_NEAR(t[0].heading_rad, deg_to_rad(20.0), 1e-15);

  // A rate whose step is not a whole number of ns: tags rounded, end included.
  const std::vector<TruthEpoch> t3 = generate_truth(s, 3.0);
  ASSERT_EQ(t3.size(), 571u);
  EXPECT_EQ(t3[1].t - t3[0].t, 333'333'333);
  EXPECT_EQ(t3[2].t - t3[0].t, 666'666'667);
  EXPECT_EQ(t3.back().t, s.start + 190 * kNsPerSecond);
  EXPECT_NEAR(rad_to_deg(t3.back().pitch_rad), 60.0, 1e-9);

  const auto speed = [](const TruthEpoch& e) { return e.v_enu_mps.norm(); };
  EXPECT_NEAR(speed(t[500]), 15.0, 1e-12);  // half way through +10 m/s in 100 s
  EXPECT_NEAR(speed(t[1000]), 20.0, 1e-12);
  EXPECT_EQ(t[999].segment, 0);
  EXPECT_EQ(t[1000].segment, 1);  // right-continuous at the boundary
  EXPECT_NEAR(rad_to_deg(t[1100].roll_rad), 22.5, 1e-10);
  EXPECT_NEAR(rad_to_deg(t[1200].roll_rad), 45.0, 1e-10);
  EXPECT_NEAR(rad_to_deg(t[1500].heading_rad), 110.0, 1e-10);
  EXPECT_NEAR(rad_to_deg(t[1900].pitch_rad), 60.0, 1e-10);
  EXPECT_NEAR(rad_to_deg(t[1900].roll_rad), 45.0, 1e-10);
  EXPECT_NEAR(speed(t[1900]), 20.0, 1e-12);
  // Velocity is along body x: nose up 60° → v_U = 20·sin 60°.
  EXPECT_NEAR(t[1900].v_enu_mps.z(), 20.0 * std::sin(deg_to_rad(60.0)), 1e-10);
  const NavEpoch n = to_nav_epoch(t[1900]);
  EXPECT_EQ(n.t, t[1900].t);
  EXPECT_EQ(n.height_m, t[1900].height_m);
  EXPECT_EQ(n.pitch_rad, t[1900].pitch_rad);
  EXPECT_TRUE(n.has_position() && n.has_velocity() && n.has_attitude());
}

TEST(Scenario, AtRestTheTruthIsEarthRateAndGravity) {
  Scenario s = base(30.0, 0.0, 90.0);  // level, nose east: body x east, y north, z up
  s.segments = {{SegmentType::Accelerate, 10.0, 0.0}};
  const std::vector<TruthEpoch> t = generate_truth(s, 100.0);
  const double lat = s.initial.lat_rad, g = normal_gravity_mps2(lat, 400.0);
  for (const TruthEpoch& e : {t.front(), t[500], t.back()}) {
    EXPECT_DOUBLE_EQ(e.lat_rad, lat);
    EXPECT_DOUBLE_EQ(e.height_m, 400.0);
    EXPECT_TRUE(e.f_ib_b_mps2.isApprox(Eigen::Vector3d(0, 0, g), 1e-14));
    EXPECT_TRUE(e.omega_ib_b_radps.isApprox(earth_rate_enu_radps(lat), 1e-14));
  }
  EXPECT_TRUE(t[7].dv_ib_b_mps.isApprox(Eigen::Vector3d(0, 0, g * 0.01), 1e-13));
  EXPECT_TRUE(t[7].dtheta_ib_b_rad.isApprox(earth_rate_enu_radps(lat) * 0.01, 1e-13));
}

// Changes beyond one turn are honoured: 750° of heading is two turns plus 30°.
TEST(Scenario, HeadingAndRollOfMoreThanOneTurn) {
  Scenario s = base(50.0, 0.0, 10.0);
  s.segments = {{SegmentType::Heading, 75.0, deg_to_rad(750.0)}, {SegmentType::Roll, 40.0, deg_to_rad(-750.0)}};
  const std::vector<TruthEpoch> t = generate_truth(s, 50.0);
  const std::size_t end_turn = 75 * 50;
  EXPECT_NEAR(rad_to_deg(t[end_turn].heading_rad), 40.0, 1e-9);
  EXPECT_NEAR(rad_to_deg(t.back().roll_rad), -30.0, 1e-9);
  // Σ gyro z over the turn: level, body z up, a right turn is −z; at rest the earth
  // rate adds ω_ie·sinφ on z whatever the heading.
  double z = 0.0, x = 0.0;
  for (std::size_t k = 1; k <= end_turn; ++k) z += t[k].dtheta_ib_b_rad.z();
  for (std::size_t k = end_turn + 1; k < t.size(); ++k) x += t[k].dtheta_ib_b_rad.x();
  EXPECT_NEAR(z, -deg_to_rad(750.0) + kEarthRate_radps * std::sin(s.initial.lat_rad) * 75.0, 1e-9);
  EXPECT_NEAR(x, -deg_to_rad(750.0) + kEarthRate_radps * std::cos(s.initial.lat_rad) * std::cos(deg_to_rad(40.0)) * 40.0,
              1e-9);
}

// Segment boundaries off the output grid: the increments still integrate exactly.
TEST(Scenario, BoundariesBetweenEpochsAreIntegratedPiecewise) {
  Scenario s = base(10.0, 0.0, 0.0);
  s.segments = {{SegmentType::Accelerate, 0.37, 0.0},
                {SegmentType::Heading, 0.3, deg_to_rad(90.0)},
                {SegmentType::Heading, 0.21, deg_to_rad(-30.0)},
                {SegmentType::Accelerate, 1.12, 0.0}};
  const std::vector<TruthEpoch> t = generate_truth(s, 1.0);
  ASSERT_EQ(t.size(), 3u);  // 2.0 s at 1 Hz
  const double earth_z = kEarthRate_radps * std::sin(s.initial.lat_rad);
  EXPECT_NEAR(t[1].dtheta_ib_b_rad.z(), -deg_to_rad(60.0) + earth_z * 1.0, 1e-12);
  EXPECT_NEAR(rad_to_deg(t[1].heading_rad), 60.0, 1e-10);
}

// Position truth against an independent reference: at h = 0 with constant heading
// and speed the path is a rhumb line, which GeographicLib::Rhumb solves exactly.
TEST(Scenario, ConstantHeadingFollowsTheRhumbLineTo1mm) {
  Scenario s = base(40.0, 100.0, 30.0);
  s.initial.height_m = 0.0;
  s.segments = {{SegmentType::Accelerate, 900.0, 0.0}};
  TruthGenerator g(s, 200.0);
  const GeographicLib::Rhumb& rhumb = GeographicLib::Rhumb::WGS84();
  TruthEpoch e;
  std::size_t k = 0;
  double worst = 0.0;
  while (g.next(e)) {
    if (k % 2000 == 0 || k + 1 == g.epoch_count()) {
      double lat = 0, lon = 0;
      rhumb.Direct(40.0, 108.0, 30.0, 100.0 * static_cast<double>(k) / 200.0, lat, lon);
      worst = std::max(worst, horizontal_m(deg_to_rad(lat), deg_to_rad(lon), e.lat_rad, e.lon_rad));
      EXPECT_NEAR(e.height_m, 0.0, 1e-9);
    }
    ++k;
  }
  EXPECT_EQ(k, 180001u);
  EXPECT_LT(worst, 1e-3) << "worst horizontal deviation " << worst << " m";
}

// Manoeuvring 15 min at 200 Hz, error estimated by Richardson extrapolation: RK4's
// error is C·h⁴, so y(100 Hz) − y(200 Hz) ≈ 15·error(200 Hz).
TEST(Scenario, ManoeuvringTruthIsGoodTo1cmOver15Minutes) {
  const Scenario s = manoeuvres_15min();
  ASSERT_NEAR(scenario_duration_s(s), 900.0, 1e-9);
  TruthGenerator fine(s, 200.0), coarse(s, 100.0);
  TruthEpoch a, b;
  double worst_h = 0.0, worst_v = 0.0, worst_dv = 0.0;
  std::size_t k = 0;
  while (fine.next(a)) {
    if (k++ % 2 != 0) continue;
    ASSERT_TRUE(coarse.next(b));
    ASSERT_EQ(a.t, b.t);
    worst_h = std::max(worst_h, horizontal_m(a.lat_rad, a.lon_rad, b.lat_rad, b.lon_rad) / 15.0);
    worst_v = std::max(worst_v, std::abs(a.height_m - b.height_m) / 15.0);
    worst_dv = std::max(worst_dv, (a.v_enu_mps - b.v_enu_mps).norm());
  }
  EXPECT_FALSE(coarse.next(b));
  EXPECT_EQ(k, 180001u);
  EXPECT_LT(worst_h, 0.01);
  EXPECT_LT(worst_v, 0.01);
  EXPECT_LT(worst_h, 1e-4) << "RK4 at 200 Hz should be far inside the 1 cm requirement";
  EXPECT_LT(worst_dv, 1e-9);  // velocity is analytic: identical at any rate
  RecordProperty("estimated_error_200Hz_m", std::to_string(worst_h));
}

// The reported velocity is the derivative of the reported position, the body rate
// is the derivative of the reported attitude, and the specific force closes the
// navigation equation — checked by central differences inside banked, pitched turns.
TEST(Scenario, RatesAndSpecificForceAreTheDerivativesOfTheTruth) {
  Scenario s = base(60.0, 80.0, 300.0);
  s.initial.roll_rad = deg_to_rad(25.0);
  s.initial.pitch_rad = deg_to_rad(8.0);
  s.segments = {{SegmentType::Heading, 20.0, deg_to_rad(120.0)},
                {SegmentType::Pitch, 10.0, deg_to_rad(-15.0)},
                {SegmentType::Roll, 10.0, deg_to_rad(-60.0)},
                {SegmentType::Accelerate, 10.0, 30.0}};
  const double rate = 200.0, dt = 1.0 / rate;
  const std::vector<TruthEpoch> t = generate_truth(s, rate);
  double worst_v = 0, worst_w = 0, worst_f = 0;
  for (std::size_t k = 1; k + 1 < t.size(); ++k) {
    const TruthEpoch &p = t[k - 1], &e = t[k], &n = t[k + 1];
    if (p.segment != n.segment) continue;  // derivatives jump at a boundary
    const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
    const Eigen::Vector3d v_fd((wrap_pi(n.lon_rad - p.lon_rad)) * (r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad),
                               (n.lat_rad - p.lat_rad) * (r.meridian_m + e.height_m), n.height_m - p.height_m);
    worst_v = std::max(worst_v, (v_fd / (2 * dt) - e.v_enu_mps).norm());

    const Eigen::Matrix3d C = C_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad});
    const Eigen::Matrix3d Cp = C_b_n_from_euler({p.heading_rad, p.pitch_rad, p.roll_rad});
    const Eigen::Matrix3d Cn = C_b_n_from_euler({n.heading_rad, n.pitch_rad, n.roll_rad});
    const Eigen::Matrix3d W = C.transpose() * (Cn - Cp) / (2 * dt);  // ≈ [ω_nb_b ×]
    const Eigen::Vector3d w_nb_fd(W(2, 1), W(0, 2), W(1, 0));
    const Eigen::Vector3d w_ie = earth_rate_enu_radps(e.lat_rad);
    const Eigen::Vector3d w_en = omega_en_n_radps(e.lat_rad, e.height_m, e.v_enu_mps);
    const Eigen::Vector3d w_nb = e.omega_ib_b_radps - C.transpose() * (w_ie + w_en);
    worst_w = std::max(worst_w, (w_nb_fd - w_nb).norm());

    const Eigen::Vector3d vdot_fd = (n.v_enu_mps - p.v_enu_mps) / (2 * dt);
    const Eigen::Vector3d vdot = C * e.f_ib_b_mps2 - (2 * w_ie + w_en).cross(e.v_enu_mps) + gravity_n_mps2(e.lat_rad, e.height_m);
    worst_f = std::max(worst_f, (vdot_fd - vdot).norm());
  }
  EXPECT_LT(worst_v, 1e-4);
  EXPECT_LT(worst_w, 1e-5);
  EXPECT_LT(worst_f, 1e-3);
  // The turn is a real one: the body rate is not trivially small.
  EXPECT_GT(t[100].omega_ib_b_radps.norm(), 0.05);
}

TEST(Scenario, LeavingTheHeightRangeThrowsWhileGenerating) {
  Scenario s = base(0.0, 1000.0, 0.0);
  s.initial.pitch_rad = deg_to_rad(80.0);
  s.segments = {{SegmentType::Accelerate, 200.0, 0.0}};  // climbs ~197 km
  EXPECT_NO_THROW(validate(s));
  try {
    generate_truth(s, 10.0);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("height"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("segment 0"), std::string::npos) << e.what();
  }
}

TEST(Scenario, StreamingAndVectorFormsAgree) {
  const Scenario s = draft_example();
  const std::vector<TruthEpoch> v = generate_truth(s, 20.0);
  std::size_t k = 0;
  bool same = true;
  generate_truth(s, 20.0, [&](const TruthEpoch& e) {
    same = same && k < v.size() && e.t == v[k].t && e.lat_rad == v[k].lat_rad && e.dv_ib_b_mps == v[k].dv_ib_b_mps;
    ++k;
  });
  EXPECT_TRUE(same);
  EXPECT_EQ(k, v.size());
}
