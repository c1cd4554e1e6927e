// Allan deviation at octave τ of a 1 h static gyro record at 2 kHz (7.2 M
// samples); target ≤ 0.15 s per curve (with its CIs and noise terms). Bias
// stability (10 s) of the same record for comparison.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "navcal/core/allan.hpp"
#include "navcal/core/units.hpp"

namespace {

using namespace navcal::core;

constexpr double kRateHz = 2000.0;
constexpr std::size_t kSamples = 7'200'000;  // 1 h

/// White rate noise (ARW 0.05 °/√h), a rate random walk (0.02 °/h/√h) and the
/// earth-rate component of a level Z gyro as the mean.
const std::vector<double>& gyro_record() {
  static const std::vector<double> y = [] {
    std::mt19937_64 rng(1);
    std::normal_distribution<double> nd(0.0, 1.0);
    const double tau0 = 1.0 / kRateHz;
    const double white = dpsh_to_radpssqrt(0.05) / std::sqrt(tau0);
    const double rrw = dph_to_radps(0.02) / 60.0 * std::sqrt(tau0);
    std::vector<double> v(kSamples);
    double walk = 0.0;
    for (auto& x : v) {
      walk += rrw * nd(rng);
      x = kEarthRate_radps * 0.5 + walk + white * nd(rng);
    }
    return v;
  }();
  return y;
}

void BM_AllanDeviationOctave_1h_2kHz(benchmark::State& state) {
  const auto& y = gyro_record();
  for (auto _ : state) {
    AllanResult r = allan_deviation(y, 1.0 / kRateHz);
    benchmark::DoNotOptimize(r.points.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(kSamples));
}
BENCHMARK(BM_AllanDeviationOctave_1h_2kHz)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BiasStability10s_1h_2kHz(benchmark::State& state) {
  const auto& y = gyro_record();
  for (auto _ : state) {
    BiasStability b = bias_stability(y, 1.0 / kRateHz);
    benchmark::DoNotOptimize(b.value);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(kSamples));
}
BENCHMARK(BM_BiasStability10s_1h_2kHz)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
