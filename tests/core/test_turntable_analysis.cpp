// Analysis of a turntable raw record: a synthetic record generated from a known
// error model (GyroSynthesizer for the gyros, the accelerometer model of
// turntable_estimators.hpp with its own noise) is analysed and every result must
// recover the truth within its stated U; presence rules, notes and refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/earth.hpp"
#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/turntable_analysis.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Truth {
  GyroErrorModel gyro;
  Eigen::Vector3d accel_bias_mps2;
  Eigen::Matrix3d accel_S;
  double accel_noise_mps2;
};

Truth example_truth() {
  Truth t;
  t.gyro.scale_factor_error = {120e-6, -60e-6, 40e-6};
  t.gyro.bias_radps = {dph_to_radps(0.5), dph_to_radps(-0.3), dph_to_radps(0.8)};
  t.gyro.misalignment_rad << 0, 4e-4, -7e-4, 9e-4, 0, 2e-4, -3e-4, 6e-4, 0;
  t.gyro.arw_radpsqrts = dpsh_to_radpssqrt(0.01);
  t.accel_bias_mps2 = {0.015, -0.01, 0.02};
  t.accel_S << 1.0 + 250e-6, 3e-4, -2e-4, -4e-4, 1.0 - 100e-6, 5e-4, 2e-4, -6e-4, 1.0 + 60e-6;
  t.accel_noise_mps2 = 1e-3;
  return t;
}

/// Generates the rows of one step: the table turns at `rate` (right-handed about up),
/// so its azimuth (clockwise from above) is ψ(t) = ψ0 − rate·t.
class RecordWriter {
 public:
  RecordWriter(const Truth& truth, double lat, std::uint64_t seed)
      : truth_(truth), lat_(lat), g_(normal_gravity_mps2(lat, 50.0)), gyro_(truth.gyro, seed), rng_(seed + 1) {}

  void step(const std::string& name, TurntableTest test, AxisUp o, double heading0, double rate, double duration_s,
            double dt = 0.02) {
    const Eigen::Vector3d w_ie_n = earth_rate_enu_radps(lat_);
    const int n = static_cast<int>(std::round(duration_s / dt));
    const Eigen::Vector3d up_b = up_in_body(o);
    std::normal_distribution<double> nd(0.0, truth_.accel_noise_mps2);
    for (int k = 0; k < n; ++k) {
      const double t = k * dt;
      const double psi = heading0 - rate * t;
      const Eigen::Matrix3d C = C_b_n_on_table(o, psi);
      const Eigen::Vector3d w_b = C.transpose() * (w_ie_n + Eigen::Vector3d(0, 0, rate));
      Eigen::Vector3d f = truth_.accel_bias_mps2 + g_ * truth_.accel_S * up_b;
      for (int i = 0; i < 3; ++i) f[i] += nd(rng_);
      rows.push_back({clock_ + t, name, test, o, test == TurntableTest::Rate ? heading0 : psi, rate,
                      gyro_.sample(w_b, dt), f});
    }
    clock_ += duration_s + 5.0;
  }

  std::vector<TurntableRow> rows;

 private:
  Truth truth_;
  double lat_;
  double g_;
  GyroSynthesizer gyro_;
  std::mt19937_64 rng_;
  double clock_ = 1000.0;
};

const double kLat = deg_to_rad(30.5);
const Site kSite{kLat, 50.0, std::nullopt};
const AxisUp kSix[6] = {AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY, AxisUp::MinusY, AxisUp::PlusZ, AxisUp::MinusZ};

void write_rate_steps(RecordWriter& w, const std::vector<double>& rates_dps, std::vector<AxisUp> axes = {
                                                                                 AxisUp::PlusX, AxisUp::PlusY,
                                                                                 AxisUp::PlusZ}) {
  for (AxisUp o : axes)
    for (double dps : rates_dps) {
      const double rate = dps_to_radps(dps);
      // One whole turn plus a part turn that the whole-turn averaging must drop.
      w.step("rate " + std::string(to_string(o)) + " " + std::to_string(dps), TurntableTest::Rate, o, 0.3, rate,
             2 * kPi / std::abs(rate) + 0.37);
    }
}

void write_four_position(RecordWriter& w, double dwell_s = 60.0) {
  for (int k = 0; k < 4; ++k)
    w.step("4pos " + std::to_string(90 * k), TurntableTest::FourPosition, AxisUp::PlusZ, deg_to_rad(10.0 + 90.0 * k),
           0.0, dwell_s);
}

void write_six_position(RecordWriter& w, int count = 6) {
  for (int k = 0; k < count; ++k)
    w.step("6pos " + std::string(to_string(kSix[k])), TurntableTest::SixPosition, kSix[k], 0.0, 0.0, 10.0);
}

std::vector<TurntableRow> full_record(std::uint64_t seed) {
  RecordWriter w(example_truth(), kLat, seed);
  write_six_position(w);
  write_rate_steps(w, {-100, -50, -20, 20, 50, 100});
  w.step("static 1", TurntableTest::Static, AxisUp::PlusZ, 0.0, 0.0, 5.0);
  write_four_position(w);
  return w.rows;
}

/// Collects |error| / U over all results; every error must be within 2U (a 95 %
/// interval misses 5 % of the time, so with ~30 results one or two may exceed U by
/// chance, very rarely 2U) and at least 85 % within U.
struct CoverageCheck {
  int n = 0;
  int within_U = 0;
  void check(double value, double U, double truth, const std::string& what) {
    ++n;
    if (std::abs(value - truth) <= U) ++within_U;
    EXPECT_LE(std::abs(value - truth), 2.0 * U) << what << ": value " << value << " truth " << truth << " U " << U;
    EXPECT_GT(U, 0.0) << what;
  }
  void check(const Estimate& e, double truth, const std::string& what) {
    check(e.value, e.expanded_uncertainty(), truth, what);
  }
  void finish() const {
    EXPECT_GE(static_cast<double>(within_U) / n, 0.85) << within_U << " of " << n << " within U";
  }
};

// Guards: the whole analysis on a record with every test, steps in mixed order:
// gyro scale factor (incl. the earth-rate input), misalignment, four-position bias,
// accelerometer six-position and 12-parameter fit all recover the synthesis truth
// within their U.
TEST(TurntableAnalysis, SyntheticRecordRecoversTruth) {
  const Truth t = example_truth();
  const auto rows = full_record(42);
  const TurntableAnalysis a = analyze_turntable(rows, kSite);
  CoverageCheck cov;
  const char* ax[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(a.gyro_scale_factor[i].has_value()) << i;
    const auto& sf = *a.gyro_scale_factor[i];
    const double K_true = 1.0 + t.gyro.scale_factor_error[i];
    cov.check(sf.K, sf.K_budget.expanded_uncertainty(), K_true, std::string("K_") + ax[i]);
    // F₀ = K·B: the intercept is the bias in output units.
    EXPECT_NEAR(sf.bias_radps, K_true * t.gyro.bias_radps[i], 5e-6);
  }
  ASSERT_TRUE(a.gyro_bias.has_value());
  for (int i = 0; i < 3; ++i) cov.check(a.gyro_bias->bias_radps[i], t.gyro.bias_radps[i], std::string("B_") + ax[i]);
  ASSERT_TRUE(a.gyro_misalignment.has_value());
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) cov.check(a.gyro_misalignment->at(i, j), t.gyro.misalignment_rad(i, j), std::string("L_") + ax[i] + ax[j]);
  ASSERT_TRUE(a.accel_six_position.has_value());
  ASSERT_TRUE(a.accel_fit.has_value());
  for (const AccelCalibration* c : {&*a.accel_six_position, &*a.accel_fit}) {
    for (int i = 0; i < 3; ++i) {
      cov.check(c->bias_mps2[i], t.accel_bias_mps2[i], std::string("b_") + ax[i]);
      cov.check(c->scale_factor[i], t.accel_S(i, i), std::string("K_a") + ax[i]);
      for (int j = 0; j < 3; ++j)
        if (i != j) cov.check(c->misalignment.at(i, j), t.accel_S(i, j), std::string("M_") + ax[i] + ax[j]);
    }
  }
  cov.finish();
  EXPECT_FALSE(a.gravity.measured);
  EXPECT_EQ(a.steps.size(), 6u + 18u + 1u + 4u);
  // The bias is resolved far below the draft's typical range (0.1–1 °/h).
  EXPECT_LT(radps_to_dph(a.gyro_bias->bias_radps[2].expanded_uncertainty()), 0.1);
}

// Guards: whole-turn selection is applied per rate step (one turn used, the extra
// 0.37 s dropped) and the earth-rate component enters the scale-factor input.
TEST(TurntableAnalysis, RateStepsUseWholeTurnsAndEarthRate) {
  RecordWriter w(example_truth(), kLat, 3);
  write_rate_steps(w, {-50, 20, 50}, {AxisUp::MinusZ});
  const auto a = analyze_turntable(w.rows, kSite);
  ASSERT_TRUE(a.gyro_scale_factor[2].has_value());
  for (const auto& s : a.steps) {
    EXPECT_EQ(s.turns, 1) << s.step;
    EXPECT_LT(s.samples_used, s.rows);
    EXPECT_NEAR(s.samples_used * 0.02 * std::abs(s.mean_rate_radps), 2 * kPi, 0.02 * std::abs(s.mean_rate_radps));
  }
  // Z down: Ω = −(ω_t + ω_ie sin φ), so the intercept is K·B_z; had the earth rate
  // been left out of the input it would be off by ω_ie sin φ ≈ 3.7e-5 rad/s.
  const Truth t = example_truth();
  EXPECT_NEAR(a.gyro_scale_factor[2]->bias_radps, (1.0 + t.gyro.scale_factor_error[2]) * t.gyro.bias_radps[2], 5e-6);
  EXPECT_EQ(a.gyro_scale_factor[2]->residuals_radps.size(), 3u);
  EXPECT_FALSE(a.gyro_misalignment.has_value());
  EXPECT_FALSE(a.gyro_bias.has_value());
  EXPECT_FALSE(a.accel_fit.has_value());
}

// Guards: rows may come in any order of steps and interleaved between steps; the
// result depends only on the steps' contents.
TEST(TurntableAnalysis, OrderOfStepsDoesNotMatter) {
  const auto rows = full_record(5);
  const auto a = analyze_turntable(rows, kSite);
  // Steps in reverse order of appearance, their rows interleaved round-robin
  // (each step's own rows stay in time order).
  std::vector<std::string> order;
  for (const auto& row : rows)
    if (std::find(order.begin(), order.end(), row.step) == order.end()) order.push_back(row.step);
  std::reverse(order.begin(), order.end());
  std::vector<std::vector<TurntableRow>> by_step(order.size());
  for (const auto& row : rows)
    by_step[static_cast<std::size_t>(std::find(order.begin(), order.end(), row.step) - order.begin())].push_back(row);
  std::vector<TurntableRow> mixed;
  for (std::size_t k = 0; mixed.size() < rows.size(); ++k)
    for (const auto& st : by_step)
      if (k < st.size()) mixed.push_back(st[k]);
  ASSERT_NE(mixed[0].step, mixed[1].step);
  const auto b = analyze_turntable(mixed, kSite);
  ASSERT_TRUE(b.gyro_bias && b.gyro_misalignment && b.accel_fit && b.accel_six_position);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(a.gyro_scale_factor[i]->K, b.gyro_scale_factor[i]->K, 1e-15);
    EXPECT_NEAR(a.gyro_bias->bias_radps[i].value, b.gyro_bias->bias_radps[i].value, 1e-18);
    EXPECT_NEAR(a.accel_fit->bias_mps2[i].value, b.accel_fit->bias_mps2[i].value, 1e-15);
  }
  EXPECT_NEAR(a.gyro_misalignment->zy.value, b.gyro_misalignment->zy.value, 1e-15);
}

bool has_note(const TurntableAnalysis& a, const std::string& needle) {
  return std::any_of(a.notes.begin(), a.notes.end(),
                     [&](const std::string& n) { return n.find(needle) != std::string::npos; });
}

// Guards: results are present only when the record holds the steps they need, and
// the notes say why one is absent or which inputs were nominal.
TEST(TurntableAnalysis, PresenceFollowsTheSteps) {
  {
    RecordWriter w(example_truth(), kLat, 8);
    write_six_position(w, 5);  // -z missing
    const auto a = analyze_turntable(w.rows, Site{kLat, 50.0, 9.7935});
    EXPECT_TRUE(a.accel_fit.has_value());
    EXPECT_FALSE(a.accel_six_position.has_value());
    EXPECT_TRUE(has_note(a, "missing -z"));
    EXPECT_FALSE(a.gyro_bias || a.gyro_misalignment || a.gyro_scale_factor[0]);
    EXPECT_TRUE(a.gravity.measured);
    EXPECT_DOUBLE_EQ(a.gravity.g_mps2, 9.7935);
  }
  {
    RecordWriter w(example_truth(), kLat, 9);
    write_rate_steps(w, {-50, 50});  // a ± pair per axis: misalignment yes, scale factor no
    write_four_position(w, 20.0);
    const auto a = analyze_turntable(w.rows, kSite);
    EXPECT_TRUE(a.gyro_misalignment.has_value());
    EXPECT_TRUE(a.gyro_bias.has_value());
    for (int i = 0; i < 3; ++i) EXPECT_FALSE(a.gyro_scale_factor[i].has_value());
    EXPECT_TRUE(has_note(a, "only 2 distinct rates"));
    EXPECT_TRUE(has_note(a, "K = 1 with a nominal Type B"));
    EXPECT_FALSE(a.accel_fit.has_value());
  }
  {
    RecordWriter w(example_truth(), kLat, 10);
    write_four_position(w, 20.0);
    const auto a = analyze_turntable(w.rows, kSite);
    EXPECT_TRUE(a.gyro_bias.has_value());
    EXPECT_TRUE(has_note(a, "L = 0 with a nominal Type B"));
  }
  {
    // A rate step shorter than a turn is used whole, with a note.
    RecordWriter w(example_truth(), kLat, 11);
    write_rate_steps(w, {-50, 50});
    w.step("slow", TurntableTest::Rate, AxisUp::PlusX, 0.0, dps_to_radps(1.0), 20.0);
    const auto a = analyze_turntable(w.rows, kSite);
    EXPECT_TRUE(has_note(a, "step 'slow' covers less than one table turn"));
    EXPECT_TRUE(a.gyro_scale_factor[0].has_value());
  }
}

void expect_error(const std::vector<TurntableRow>& rows, const std::string& needle) {
  try {
    analyze_turntable(rows, kSite);
    ADD_FAILURE() << "no error; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Guards: every refusal of the record names the step and the problem.
TEST(TurntableAnalysis, RefusesBadRecords) {
  RecordWriter w(example_truth(), kLat, 12);
  write_four_position(w, 2.0);
  const auto good = w.rows;
  ASSERT_NO_THROW(analyze_turntable(good, kSite));
  {
    auto r = good;
    std::swap(r[3], r[4]);
    expect_error(r, "time goes backwards");
  }
  {
    auto r = good;
    r[4].time_s = r[3].time_s;
    expect_error(r, "duplicated time");
  }
  {
    auto r = good;
    r[7].gyro_radps[1] = kNaN;
    expect_error(r, "gyro output is not finite");
  }
  {
    auto r = good;
    r[7].accel_mps2[2] = std::numeric_limits<double>::infinity();
    expect_error(r, "accelerometer output is not finite");
  }
  {
    auto r = good;
    r[9].orientation = static_cast<AxisUp>(11);
    expect_error(r, "unknown orientation");
  }
  {
    auto r = good;
    r[9].test = static_cast<TurntableTest>(9);
    expect_error(r, "unknown test");
  }
  {
    auto r = good;
    r[9].orientation = AxisUp::MinusZ;
    expect_error(r, "mixes orientations");
  }
  {
    std::vector<TurntableRow> r;
    for (const auto& row : good)
      if (row.step != "4pos 270") r.push_back(row);
    expect_error(r, "at least 4 static positions");
  }
  {
    auto r = good;
    for (auto& row : r)
      if (row.step == "4pos 90") row.rate_radps = dps_to_radps(1.0);
    expect_error(r, "step '4pos 90' (four_position) has the table turning");
  }
  {
    auto r = good;
    r.push_back(r.front());
    r.back().step = "lonely";
    expect_error(r, "step 'lonely' has 1 row");
  }
  {
    RecordWriter w1(example_truth(), kLat, 13);
    w1.step("r1", TurntableTest::Rate, AxisUp::PlusX, 0.0, dps_to_radps(50), 8.0);
    w1.step("r2", TurntableTest::Rate, AxisUp::PlusX, 0.0, dps_to_radps(50), 8.0);
    expect_error(w1.rows, "all at one rate");
  }
  {
    RecordWriter w2(example_truth(), kLat, 14);
    for (AxisUp o : {AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY, AxisUp::MinusY})
      w2.step(std::string(to_string(o)), TurntableTest::SixPosition, o, 0.0, 0.0, 1.0);
    expect_error(w2.rows, "do not determine");
  }
  EXPECT_THROW(analyze_turntable(good, Site{2.0, 0.0, std::nullopt}), std::invalid_argument);
  EXPECT_THROW(analyze_turntable(std::vector<TurntableRow>{}, kSite), std::invalid_argument);
}

// Guards: the names of the tests round-trip (the CLI parses them).
TEST(TurntableAnalysis, TestNames) {
  for (TurntableTest t : {TurntableTest::Rate, TurntableTest::FourPosition, TurntableTest::SixPosition,
                          TurntableTest::Static})
    EXPECT_EQ(parse_turntable_test(to_string(t)), t);
  EXPECT_FALSE(parse_turntable_test("six-position").has_value());
}

}  // namespace
}  // namespace navcal::core
