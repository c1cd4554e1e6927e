// Uncertainty budgets of the navigation comparisons (record_compare.hpp) against
// Monte Carlo simulations of the same model (JJF 1059.2), and compare_runs.
//
// The model: a vehicle on a circle at 10 m/s, recorded at 10 Hz for 1000 s. The
// terminal's error on each axis is a constant mean plus a first-order Gauss–Markov
// process (τ = 5 s); the reference given to the comparison carries its own constant
// error per axis, drawn once per run from its stated uncertainty; the terminal's
// time tags are off by a constant drawn from theirs. The measurand, the terminal's
// RMS error, is known exactly: √Σ(μ_i² + σ_i²).
#include <gtest/gtest.h>

#include <GeographicLib/LocalCartesian.hpp>

#include <cmath>
#include <initializer_list>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "navcal/core/frames.hpp"
#include "navcal/core/record_compare.hpp"
#include "navcal/core/units.hpp"

namespace navcal::core {
namespace {

constexpr GpsTimeNs kT0 = 1'400'000'000LL * kNsPerSecond;
constexpr double kRate = 10.0, kDuration = 1000.0;
constexpr double kLat0 = 0.6, kLon0 = 2.0, kH0 = 50.0;

struct Truth {
  std::vector<double> t;  // s from kT0
  std::vector<Eigen::Vector3d> p_enu, v_enu;
  std::vector<double> heading, pitch, roll;
};

Eigen::Vector3d truth_p(double t) {
  const double R = 500.0, w = 10.0 / R;
  return {R * std::sin(w * t), R * (1.0 - std::cos(w * t)), 0.0};
}
Eigen::Vector3d truth_v(double t) {
  const double R = 500.0, w = 10.0 / R;
  return {R * w * std::cos(w * t), R * w * std::sin(w * t), 0.0};
}
double truth_heading(double t) {
  const Eigen::Vector3d v = truth_v(t);
  return std::atan2(v.x(), v.y());
}

/// A geodetic epoch of an ENU state near the origin (first-order map: the
/// offsets here are metres, where its error is far below a micrometre).
NavEpoch epoch(GpsTimeNs t, const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& att,
              double heading_base = 0.0) {
  const RadiiOfCurvature r = radii_of_curvature(kLat0);
  NavEpoch e;
  e.t = t;
  e.lat_rad = kLat0 + p.y() / (r.meridian_m + kH0);
  e.lon_rad = kLon0 + p.x() / ((r.prime_vertical_m + kH0) * std::cos(kLat0));
  e.height_m = kH0 + p.z();
  e.v_enu_mps = v;
  e.heading_rad = wrap_two_pi(heading_base + att.x());
  e.pitch_rad = att.y();
  e.roll_rad = att.z();
  e.solution = NavSolution::RtkFixed;
  return e;
}

struct ErrorModel {
  Eigen::Vector3d mean, sigma;  // per axis
  double tau_s = 5.0;
};

/// AR(1) samples of a stationary Gauss–Markov process at kRate, one per axis.
class GaussMarkov {
 public:
  GaussMarkov(const ErrorModel& m, std::mt19937_64& rng) : m_(m), rng_(rng) {
    phi_ = std::exp(-1.0 / (kRate * m.tau_s));
    for (int i = 0; i < 3; ++i) x_[i] = m.sigma[i] * nd_(rng_);
  }
  Eigen::Vector3d next() {
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) {
      x_[i] = phi_ * x_[i] + m_.sigma[i] * std::sqrt(1.0 - phi_ * phi_) * nd_(rng_);
      out[i] = m_.mean[i] + x_[i];
    }
    return out;
  }

 private:
  ErrorModel m_;
  std::mt19937_64& rng_;
  std::normal_distribution<double> nd_{0.0, 1.0};
  double phi_;
  double x_[3];
};

double rms_truth(const ErrorModel& m) { return std::sqrt(m.mean.squaredNorm() + m.sigma.squaredNorm()); }
/// The same over some axes.
double rms_truth(const ErrorModel& m, std::initializer_list<int> axes) {
  double s = 0.0;
  for (int i : axes) s += m.mean[i] * m.mean[i] + m.sigma[i] * m.sigma[i];
  return std::sqrt(s);
}

struct Trial {
  double delta_p, u_p, U_p, delta_v, u_v, U_v, delta_a, u_a, U_a;
  double horiz, u_horiz, U_horiz, vert, u_vert, U_vert, heading, u_heading, U_heading;
};

struct McModel {
  ErrorModel pos{{0.2, -0.1, 0.3}, {0.3, 0.3, 0.5}};
  ErrorModel vel{{0.01, 0.0, -0.01}, {0.03, 0.03, 0.05}};
  ErrorModel att{{1e-3, -5e-4, 2e-4}, {1e-3, 5e-4, 5e-4}};
  NavReferenceUncertainty u;
  McModel() {
    u.position_enu_m = {0.05, 0.05, 0.08};
    u.velocity_enu_mps = {0.005, 0.005, 0.008};
    u.attitude_rad = {2e-4, 1e-4, 1e-4};
    u.time_tag_s = 0.005;
  }
};

/// One simulated run through compare_run.
Trial simulate(const McModel& m, std::mt19937_64& rng) {
  std::normal_distribution<double> nd(0.0, 1.0);
  // The reference's own constant errors and the time-tag error of this run.
  Eigen::Vector3d rp, rv, ra;
  for (int i = 0; i < 3; ++i) {
    rp[i] = m.u.position_enu_m[i] * nd(rng);
    rv[i] = m.u.velocity_enu_mps[i] * nd(rng);
    ra[i] = m.u.attitude_rad[i] * nd(rng);
  }
  const double tau = m.u.time_tag_s * nd(rng);
  const auto n = static_cast<int>(kDuration * kRate);
  std::vector<NavEpoch> ref, term;
  ref.reserve(n + 1);
  term.reserve(n);
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t) + rp, truth_v(t) + rv, ra,
                        truth_heading(t)));
  }
  GaussMarkov ep(m.pos, rng), ev(m.vel, rng), ea(m.att, rng);
  for (int k = 0; k < n; ++k) {
    const double t = (k + 0.5) / kRate;  // between reference epochs
    // The terminal's state at t, tagged t + τ.
    const GpsTimeNs tag = kT0 + static_cast<GpsTimeNs>(std::llround((t + tau) * 1e9));
    term.push_back(epoch(tag, truth_p(t) + ep.next(), truth_v(t) + ev.next(), ea.next(), truth_heading(t)));
  }
  NavCompareOptions o;
  o.reference_uncertainty = m.u;
  o.max_reference_gap_s = 0.2;
  o.span = ReferenceSpan::DropOutside;
  const NavRunResult r = compare_run(term, ref, o);
  const auto& bp = r.position.budget;
  const auto& bv = r.velocity.budget;
  const auto& ba = r.attitude.budget;
  const auto& bh = r.position.horizontal_budget;
  const auto& bu = r.position.vertical_budget;
  const auto& bhd = r.attitude.heading.rms_budget;
  return {r.position.deviation_m,    bp.combined_standard_uncertainty(),  bp.expanded_uncertainty(),
          r.velocity.deviation_mps,  bv.combined_standard_uncertainty(),  bv.expanded_uncertainty(),
          r.attitude.deviation_rad,  ba.combined_standard_uncertainty(),  ba.expanded_uncertainty(),
          r.position.horizontal_rms_m, bh.combined_standard_uncertainty(), bh.expanded_uncertainty(),
          r.position.vertical_rms_m, bu.combined_standard_uncertainty(),  bu.expanded_uncertainty(),
          r.attitude.heading.rms,    bhd.combined_standard_uncertainty(), bhd.expanded_uncertainty()};
}

struct Summary {
  double mc_std = 0.0, mean_u = 0.0, coverage = 0.0;
};

Summary summarise(const std::vector<Trial>& trials, double truth, double Trial::*value, double Trial::*u,
                  double Trial::*U) {
  Summary s;
  double mean = 0.0;
  for (const auto& t : trials) mean += t.*value;
  mean /= static_cast<double>(trials.size());
  double ss = 0.0;
  int covered = 0;
  for (const auto& t : trials) {
    ss += (t.*value - mean) * (t.*value - mean);
    s.mean_u += t.*u;
    covered += std::abs(t.*value - truth) <= t.*U ? 1 : 0;
  }
  s.mc_std = std::sqrt(ss / static_cast<double>(trials.size() - 1));
  s.mean_u /= static_cast<double>(trials.size());
  s.coverage = covered / static_cast<double>(trials.size());
  return s;
}

// Guards: the deviation budgets (Type A by batch means; the reference, the time
// tags) predict the scatter of δ over repeated runs, and U covers the true RMS
// error in about 95 % of them: the 3-D deviations, the horizontal and vertical
// position RMS and the heading RMS.
TEST(NavUncertainty, DeviationBudgetsAgreeWithMonteCarlo) {
  const McModel m;
  std::mt19937_64 rng(2024);
  std::vector<Trial> trials;
  constexpr int kTrials = 240;
  for (int i = 0; i < kTrials; ++i) trials.push_back(simulate(m, rng));
  const struct {
    const char* name;
    double truth;
    double Trial::*value;
    double Trial::*u;
    double Trial::*U;
  } cases[] = {{"position", rms_truth(m.pos), &Trial::delta_p, &Trial::u_p, &Trial::U_p},
               {"velocity", rms_truth(m.vel), &Trial::delta_v, &Trial::u_v, &Trial::U_v},
               {"attitude", rms_truth(m.att), &Trial::delta_a, &Trial::u_a, &Trial::U_a},
               {"horizontal", rms_truth(m.pos, {0, 1}), &Trial::horiz, &Trial::u_horiz, &Trial::U_horiz},
               {"vertical", rms_truth(m.pos, {2}), &Trial::vert, &Trial::u_vert, &Trial::U_vert},
               {"heading", rms_truth(m.att, {0}), &Trial::heading, &Trial::u_heading, &Trial::U_heading}};
  for (const auto& c : cases) {
    const Summary s = summarise(trials, c.truth, c.value, c.u, c.U);
    SCOPED_TRACE(c.name);
    EXPECT_GT(s.mean_u / s.mc_std, 0.75) << "budget u " << s.mean_u << " vs Monte Carlo " << s.mc_std;
    EXPECT_LT(s.mean_u / s.mc_std, 1.33) << "budget u " << s.mean_u << " vs Monte Carlo " << s.mc_std;
    EXPECT_GE(s.coverage, 0.90);
    EXPECT_LE(s.coverage, 0.99);
    RecordProperty(std::string(c.name) + "_coverage", std::to_string(s.coverage));
    RecordProperty(std::string(c.name) + "_u_over_mc", std::to_string(s.mean_u / s.mc_std));
  }
}

// Guards: the budget's components are the ones the header names, with the
// sensitivities of the model, and only those whose input is given.
TEST(NavUncertainty, DeviationBudgetComponents) {
  McModel m;
  m.u.lever_arm_m = 0.01;
  std::mt19937_64 rng(7);
  const auto n = static_cast<int>(kDuration * kRate);
  std::vector<NavEpoch> ref, term;
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t), truth_v(t), Eigen::Vector3d::Zero()));
  }
  GaussMarkov ep(m.pos, rng);
  for (int k = 0; k < n; ++k) {
    const double t = (k + 0.5) / kRate;
    term.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t) + ep.next(), truth_v(t), Eigen::Vector3d::Zero()));
  }
  NavCompareOptions o;
  o.reference_uncertainty = m.u;
  const NavRunResult r = compare_run(term, ref, o);
  std::vector<std::string> names;
  for (const auto& c : r.position.budget.components()) names.push_back(c.name);
  const std::vector<std::string> expected = {"finite record: batch means of 10 blocks", "reference position east",
                                             "reference position north", "reference position up",
                                             "reference position (second order)", "time tags",
                                             "time tags (second order)", "lever arm (bound, 3 components)"};
  EXPECT_EQ(names, expected);
  const auto& c = r.position.budget.components();
  EXPECT_EQ(c[0].type, UncertaintyType::A);
  EXPECT_DOUBLE_EQ(c[0].degrees_of_freedom, 9.0);
  const double d = r.position.deviation_m;
  EXPECT_NEAR(c[1].sensitivity, -r.position.east.mean / d, 1e-12);
  EXPECT_NEAR(c[3].sensitivity, -r.position.up.mean / d, 1e-12);
  EXPECT_NEAR(c[7].standard_uncertainty, std::sqrt(3.0) * 0.01, 1e-15);
  // Velocity and attitude: no time-tag or lever-arm terms (the record gives no
  // acceleration or body rate to scale them by).
  for (const auto& comp : r.velocity.budget.components()) EXPECT_EQ(comp.name.find("time"), std::string::npos);
  // Without any Type B input the budget is the Type A term alone; with batches
  // set, that many blocks.
  NavCompareOptions plain;
  plain.batches = 20;
  const NavRunResult q = compare_run(term, ref, plain);
  ASSERT_EQ(q.position.budget.components().size(), 1u);
  EXPECT_EQ(q.position.budget.components()[0].name, "finite record: batch means of 20 blocks");
  plain.batches = 1;
  EXPECT_THROW(compare_run(term, ref, plain), std::invalid_argument);
}

// Guards: with an RMS far below the reference's uncertainty (here the horizontal
// error is ~0 while u = 0.02 m per axis) the series does not hold; the bound
// √Σu_i² takes its place instead of a second-order term of metres.
TEST(NavUncertainty, ReferenceTermBoundedWhenTheRmsIsSmall) {
  const auto n = static_cast<int>(300 * kRate);
  std::vector<NavEpoch> ref, term;
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t), truth_v(t),
                        Eigen::Vector3d::Zero(), truth_heading(t)));
  }
  for (int k = 1; k < n; ++k) {
    const double t = k / kRate;
    term.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)),
                         truth_p(t) + Eigen::Vector3d(1e-4, -1e-4, 0.5), truth_v(t), Eigen::Vector3d::Zero(),
                         truth_heading(t)));
  }
  NavCompareOptions o;
  o.reference_uncertainty.position_enu_m = Eigen::Vector3d::Constant(0.02);
  o.reference_uncertainty.time_tag_s = 0.01;
  const NavRunResult r = compare_run(term, ref, o);
  ASSERT_LT(r.position.horizontal_rms_m, 1e-3);
  const auto& h = r.position.horizontal_budget;
  EXPECT_LE(h.combined_standard_uncertainty(), std::hypot(std::sqrt(2.0) * 0.02, 10.0 * 0.01) + 1e-9);
  bool bounded = false;
  for (const auto& c : h.components()) bounded = bounded || c.name.find("bound") != std::string::npos;
  EXPECT_TRUE(bounded);
  // The vertical RMS (0.5 m) is far above u: the series, first order in full.
  const auto& v = r.position.vertical_budget;
  ASSERT_GE(v.components().size(), 1u);
  bool first_order_up = false;
  for (const auto& c : v.components())
    first_order_up = first_order_up || (c.name == "reference position up" && std::abs(c.sensitivity + 1.0) < 1e-6);
  EXPECT_TRUE(first_order_up);
}

// Guards: the precision budget (Type A, ν = runs − 1 per axis, combined by
// Welch–Satterthwaite) predicts the scatter of σ_p over repeated sets of three
// runs and covers the true σ_p in about 95 % of them (about 91 % is what a
// symmetric interval can do for a standard deviation of ν = 6).
TEST(NavUncertainty, PrecisionBudgetAgreesWithMonteCarlo) {
  std::mt19937_64 rng(99);
  std::normal_distribution<double> nd;
  const Eigen::Vector3d s_true(0.2, 0.3, 0.25);  // run-to-run std of the run mean, per axis
  const double sigma_true = s_true.norm();
  constexpr int kSets = 400;
  std::vector<double> sigma, u, U;
  for (int set = 0; set < kSets; ++set) {
    std::vector<NavRunResult> runs(3);
    for (auto& r : runs) {
      r.has_position = true;
      r.position.east.mean = s_true.x() * nd(rng);
      r.position.north.mean = 1.0 + s_true.y() * nd(rng);
      r.position.up.mean = -2.0 + s_true.z() * nd(rng);
    }
    const NavPrecision p = precision_across_runs(runs);
    ASSERT_EQ(p.position_budget.components().size(), 1u);
    sigma.push_back(p.position_m);
    u.push_back(p.position_budget.combined_standard_uncertainty());
    U.push_back(p.position_budget.expanded_uncertainty());
  }
  double mean = 0.0, mean_u = 0.0;
  for (int i = 0; i < kSets; ++i) mean += sigma[i], mean_u += u[i];
  mean /= kSets;
  mean_u /= kSets;
  double ss = 0.0;
  int covered = 0;
  for (int i = 0; i < kSets; ++i) {
    ss += (sigma[i] - mean) * (sigma[i] - mean);
    covered += std::abs(sigma[i] - sigma_true) <= U[i] ? 1 : 0;
  }
  const double mc = std::sqrt(ss / (kSets - 1));
  EXPECT_GT(mean_u / mc, 0.75) << mean_u << " vs " << mc;
  EXPECT_LT(mean_u / mc, 1.33) << mean_u << " vs " << mc;
  const double coverage = covered / static_cast<double>(kSets);
  EXPECT_GE(coverage, 0.86);
  EXPECT_LE(coverage, 0.99);
}

// Guards: the hold error's budget at one epoch: first order c = −e/|e|, the
// second-order term, by hand for e = (3, 4, 0) m and u = 0.1 m per axis.
TEST(NavUncertainty, OutageHoldBudgetByHand) {
  const auto n = static_cast<int>(200 * kRate);
  std::vector<NavEpoch> ref, term;
  // At rest at the frame's origin: the test's first-order geodetic map is exact
  // there to micrometres.
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), Eigen::Vector3d::Zero(),
                        Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()));
  }
  for (int k = 10; k < n - 10; ++k) {
    const double t = k / kRate;
    const double hold = std::max(0.0, t - 50.0) / 60.0;  // grows to (3, 4, 0) m at 60 s after the cut
    NavEpoch e = epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), hold * Eigen::Vector3d(3, 4, 0),
                       Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    e.solution = t >= 50.0 ? NavSolution::InertialOnly : NavSolution::RtkFixed;
    term.push_back(e);
  }
  NavCompareOptions o;
  o.reference_uncertainty.position_enu_m = Eigen::Vector3d::Constant(0.1);
  OutageOptions oo;
  oo.after_s = {60.0};
  const OutageHold h = outage_hold(term, ref, oo, o);
  ASSERT_EQ(h.hold.size(), 1u);
  ASSERT_TRUE(h.hold[0].available);
  EXPECT_NEAR(h.hold[0].error_3d_m, 5.0, 1e-5);
  const auto& c = h.hold[0].budget.components();
  ASSERT_EQ(c.size(), 4u);
  EXPECT_NEAR(c[0].sensitivity, -0.6, 1e-5);
  EXPECT_NEAR(c[1].sensitivity, -0.8, 1e-5);
  EXPECT_NEAR(c[2].sensitivity, 0.0, 1e-5);
  EXPECT_NEAR(c[3].standard_uncertainty, 0.002, 1e-7);  // √(½·u⁴·Σ H²) = √(4e-6)
  EXPECT_NEAR(h.hold[0].budget.combined_standard_uncertainty(), std::sqrt(0.01 + 4e-6), 1e-7);
  EXPECT_DOUBLE_EQ(h.hold[0].budget.coverage_factor(), 2.0);  // Type B only: ν = ∞
}

// Guards the horizontal and vertical hold errors' budgets: the reference's
// east/north terms for the one, its up term for the other (error (3, 4, 12) m
// at 60 s, u = 0.1 m per axis).
TEST(NavUncertainty, OutageHoldHorizontalAndVerticalBudgetsByHand) {
  const auto n = static_cast<int>(200 * kRate);
  std::vector<NavEpoch> ref, term;
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), Eigen::Vector3d::Zero(),
                        Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()));
  }
  for (int k = 10; k < n - 10; ++k) {
    const double t = k / kRate;
    const double hold = std::max(0.0, t - 50.0) / 60.0;
    NavEpoch e = epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), hold * Eigen::Vector3d(3, 4, 12),
                       Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    e.solution = t >= 50.0 ? NavSolution::InertialOnly : NavSolution::RtkFixed;
    term.push_back(e);
  }
  NavCompareOptions o;
  o.reference_uncertainty.position_enu_m = Eigen::Vector3d::Constant(0.1);
  OutageOptions oo;
  oo.after_s = {60.0};
  const OutageHoldPoint p = outage_hold(term, ref, oo, o).hold.at(0);
  ASSERT_TRUE(p.available);
  EXPECT_NEAR(p.error_3d_m, 13.0, 1e-4);
  EXPECT_NEAR(p.horizontal_m, 5.0, 1e-4);
  EXPECT_NEAR(p.vertical_m, 12.0, 1e-4);
  const auto& h = p.horizontal_budget.components();
  ASSERT_GE(h.size(), 2u);
  EXPECT_NEAR(h[0].sensitivity, -0.6, 1e-5);
  EXPECT_NEAR(h[1].sensitivity, -0.8, 1e-5);
  for (const auto& c : h) EXPECT_EQ(c.name.find(" up"), std::string::npos) << c.name << ": no up term in the horizontal error";
  // First order 0.1 m, second order √(½·u⁴·Σ H²) with H = (I − ccᵀ)/δ over east and north: √(½·1e-4·(1/25)).
  EXPECT_NEAR(p.horizontal_budget.combined_standard_uncertainty(), std::sqrt(0.01 + 0.5 * 1e-4 / 25.0), 1e-7);
  const auto& v = p.vertical_budget.components();
  ASSERT_EQ(v.size(), 1u) << "the up term alone (its second order is 0)";
  EXPECT_NEAR(v[0].sensitivity, -1.0, 1e-9);
  EXPECT_NEAR(p.vertical_budget.combined_standard_uncertainty(), 0.1, 1e-9);
  EXPECT_GT(p.budget.combined_standard_uncertainty(), 0.0);
}

// Guards: compare_runs gives compare_run's results, bit for bit, on any number of
// threads, for records of several pieces (2¹⁷ epochs each), and so does
// evaluate_run on the stored alignment; the run that fails is named.
TEST(CompareRuns, SameAsOneByOneOnAnyThreadCount) {
  const McModel m;
  std::mt19937_64 rng(5);
  const auto n = static_cast<int>(14000 * kRate);  // 140 000 epochs: two pieces
  std::vector<NavEpoch> ref;
  for (int k = 0; k <= n; ++k) {
    const double t = k / kRate;
    ref.push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t), truth_v(t),
                        Eigen::Vector3d::Zero(), truth_heading(t)));
  }
  std::vector<std::vector<NavEpoch>> terms(3);
  for (std::size_t r = 0; r < terms.size(); ++r) {
    GaussMarkov ep(m.pos, rng), ev(m.vel, rng), ea(m.att, rng);
    const int first = 20 * static_cast<int>(r), last = r == 1 ? n / 2 : n - 5;  // the middle one: one piece
    for (int k = first; k < last; ++k) {
      const double t = (k + 0.25) / kRate;
      terms[r].push_back(epoch(kT0 + static_cast<GpsTimeNs>(std::llround(t * 1e9)), truth_p(t) + ep.next(),
                               truth_v(t) + ev.next(), ea.next(), truth_heading(t)));
    }
  }
  const std::vector<std::span<const NavEpoch>> spans(terms.begin(), terms.end());
  NavCompareOptions o;
  o.reference_uncertainty = m.u;
  o.threads = 1;
  std::vector<NavRunResult> one;
  for (const auto& t : terms) one.push_back(compare_run(t, ref, o));
  for (unsigned threads : {1u, 2u}) {
    o.threads = threads;
    const std::vector<NavRunResult> all = compare_runs(spans, ref, o);
    ASSERT_EQ(all.size(), 3u);
    for (std::size_t r = 0; r < 3; ++r) {
      SCOPED_TRACE("run " + std::to_string(r) + ", threads " + std::to_string(threads));
      EXPECT_EQ(all[r].epochs, one[r].epochs);
      EXPECT_EQ(all[r].position.deviation_m, one[r].position.deviation_m);
      EXPECT_EQ(all[r].position.east.mean, one[r].position.east.mean);
      EXPECT_EQ(all[r].position.r95_m, one[r].position.r95_m);
      EXPECT_EQ(all[r].velocity.deviation_mps, one[r].velocity.deviation_mps);
      EXPECT_EQ(all[r].attitude.deviation_rad, one[r].attitude.deviation_rad);
      EXPECT_EQ(all[r].time_offset.offset_s, one[r].time_offset.offset_s);
      EXPECT_EQ(all[r].position.budget.expanded_uncertainty(), one[r].position.budget.expanded_uncertainty());
    }
  }
  // The stored alignment evaluates to the same numbers, and the merged moments
  // are those of one pass over it, to rounding.
  const AlignedRecord a = align_records(terms[0], ref, o);
  const NavRunResult stored = evaluate_run(a);
  EXPECT_EQ(stored.position.deviation_m, one[0].position.deviation_m);
  EXPECT_EQ(stored.position.cep50_m, one[0].position.cep50_m);
  EXPECT_EQ(stored.velocity.north.std, one[0].velocity.north.std);
  EXPECT_EQ(stored.time_offset.offset_s, one[0].time_offset.offset_s);
  double sum = 0.0, sq = 0.0;
  for (const auto& e : a.epochs) sum += e.position_error_enu_m.x(), sq += e.position_error_enu_m.squaredNorm();
  const double nn = static_cast<double>(a.epochs.size());
  EXPECT_NEAR(one[0].position.east.mean, sum / nn, 1e-12);
  EXPECT_NEAR(one[0].position.deviation_m, std::sqrt(sq / nn), 1e-12);

  // A damaged second run: the error names it.
  terms[1][100].t = terms[1][99].t;
  const std::vector<std::span<const NavEpoch>> bad(terms.begin(), terms.end());
  try {
    compare_runs(bad, ref, o);
    FAIL() << "no error for a duplicated time tag";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("run 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("duplicated"), std::string::npos) << e.what();
  }
  EXPECT_THROW(compare_runs({}, ref, o), std::invalid_argument);
  // An epoch tagged far beyond the record's last (where the reference was not
  // projected ahead): the order error, not a read outside the projection.
  std::vector<NavEpoch> jump = terms[1];
  jump[100].t = ref[120000].t + 1'000'000;
  try {
    compare_run(jump, ref, o);
    FAIL() << "no error for a time tag going back";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("epoch 101"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("earlier than the previous"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace navcal::core
