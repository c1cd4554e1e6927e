// GNSS/INS filter throughput. Target: one hour at 200 Hz IMU with 10 Hz fixes
// (720,000 epochs) at ≥ 200,000 IMU epochs per second on one core — predict on every
// increment, covariance every 0.05 s, position + velocity update at every fix.
// The IMU and the fixes are made once, outside the timed loop.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "navcal/core/frames.hpp"
#include "navcal/core/gnss_ins_filter.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/random.hpp"
#include "navcal/core/strapdown.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"

#include "hour_scenario.hpp"

namespace {

using namespace navcal::core;

const Eigen::Vector3d kLeverArm_b_m(0.5, 0.1, 1.0);

struct Input {
  NavState initial;
  std::vector<ImuIncrement> imu;
  std::vector<GnssFix> fixes;           // one per 20 increments
  std::vector<std::size_t> fix_after;   // index of the increment each fix follows
};

// The tactical-grade IMU of the filter tests, or (ideal) a perfect one.
Input make_input(bool ideal) {
  Input in;
  ImuErrorModel m;
  if (!ideal) {
    m.gyro.bias_radps = Eigen::Vector3d::Constant(dph_to_radps(1.0));
    m.gyro.arw_radpsqrts = dpsh_to_radpssqrt(0.1);
    m.accel.bias_mps2 = Eigen::Vector3d::Constant(1e-3 * kStandardGravity_mps2);
    m.accel.vrw_mpspsqrts = 0.05 / 60.0;
  }
  NormalStream noise(5);
  std::size_t k = 0;
  synthesize_imu(navcal::bench::hour_scenario(), 200.0, m, 42, [&](const TruthEpoch& e, const ImuIncrement* imu) {
    if (!imu) {
      in.initial = nav_state_from_truth(e);
      return;
    }
    in.imu.push_back(*imu);
    if (++k % 20 != 0) return;
    const RadiiOfCurvature r = radii_of_curvature(e.lat_rad);
    // The antenna at kLeverArm_b_m, plus noise.
    const Eigen::Matrix3d C = C_b_n_from_euler({e.heading_rad, e.pitch_rad, e.roll_rad});
    const Eigen::Vector3d d = C * kLeverArm_b_m + Eigen::Vector3d(0.05 * noise(), 0.05 * noise(), 0.1 * noise());
    GnssFix f;
    f.t = e.t;
    f.lat_rad = e.lat_rad + d.y() / (r.meridian_m + e.height_m);
    f.lon_rad = e.lon_rad + d.x() / ((r.prime_vertical_m + e.height_m) * std::cos(e.lat_rad));
    f.height_m = e.height_m + d.z();
    f.sigma_enu_m = {0.05, 0.05, 0.1};
    f.has_velocity = true;
    f.v_enu_mps = e.v_enu_mps + C * e.omega_ib_b_radps.cross(kLeverArm_b_m) +
                  0.02 * Eigen::Vector3d(noise(), noise(), noise());
    f.sigma_v_enu_mps.setConstant(0.02);
    in.fixes.push_back(f);
    in.fix_after.push_back(in.imu.size() - 1);
  });
  return in;
}

// The filter of the tactical-grade input: its white noise and the lever arm.
GnssInsConfig filter_config() {
  GnssInsConfig c;
  c.noise.gyro_arw_radpsqrts = dpsh_to_radpssqrt(0.1);
  c.noise.accel_vrw_mpspsqrts = 0.05 / 60.0;
  c.lever_arm_b_m = kLeverArm_b_m;
  return c;
}

// One pass over the hour: predict on every increment, update at every fix,
// then `after_epoch(f)` (what it returns is added to the checksum).
template <class AfterEpoch>
double run_hour(const Input& in, const GnssInsConfig& c, AfterEpoch&& after_epoch) {
  GnssInsFilter f(in.initial, c);
  std::size_t next_fix = 0;
  double checksum = 0.0;
  for (std::size_t i = 0; i < in.imu.size(); ++i) {
    f.predict(in.imu[i]);
    if (next_fix < in.fixes.size() && in.fix_after[next_fix] == i) checksum += f.update(in.fixes[next_fix++]).nis;
    checksum += after_epoch(f);
  }
  return checksum + f.state().lat_rad + f.gyro_bias_radps().x();
}

void BM_FilterHour200HzImu10HzFixes(benchmark::State& state) {
  static const Input in = make_input(false);
  const GnssInsConfig c = filter_config();
  for (auto _ : state) benchmark::DoNotOptimize(run_hour(in, c, [](const GnssInsFilter&) { return 0.0; }));
  state.counters["epochs"] = static_cast<double>(in.imu.size());
  state.counters["fixes"] = static_cast<double>(in.fixes.size());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * in.imu.size()));
}
BENCHMARK(BM_FilterHour200HzImu10HzFixes)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// A terminal reporting its 1σ with every 200 Hz output epoch (INSPVAXA, the
// virtual terminal): the filter of the benchmark above plus, at each epoch,
// the variances by the full covariance() (arg 0) or by covariance_diagonal()
// (arg 1). The ratio of the two is the saving of every simulator run.
void BM_FilterHourWithSigmaEveryEpoch(benchmark::State& state) {
  static const Input in = make_input(false);
  const bool diagonal = state.range(0) == 1;
  const GnssInsConfig c = filter_config();
  for (auto _ : state)
    benchmark::DoNotOptimize(run_hour(in, c, [diagonal](const GnssInsFilter& f) {
      return diagonal ? f.covariance_diagonal()(GnssInsFilter::kPosition) : f.covariance()(0, 0);
    }));
  state.SetLabel(diagonal ? "covariance_diagonal()" : "covariance()");
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * in.imu.size()));
}
BENCHMARK(BM_FilterHourWithSigmaEveryEpoch)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// The mechanisation alone over the same hour (ideal IMU: a free-running solution with
// the biased one leaves the height range through the unstable vertical channel): the
// floor the filter sits on.
void BM_FilterBaselineStrapdownOnlyHour200Hz(benchmark::State& state) {
  static const Input in = make_input(true);
  for (auto _ : state) {
    Strapdown ins(in.initial);
    for (const ImuIncrement& inc : in.imu) ins.update(inc);
    benchmark::DoNotOptimize(ins.state().lat_rad);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * in.imu.size()));
}
BENCHMARK(BM_FilterBaselineStrapdownOnlyHour200Hz)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
