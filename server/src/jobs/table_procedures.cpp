// The table items, acquisition only, built from the shared phases (phases.hpp).
// Each returns its plan's device time up front (for progress and the ETA) and
// tags what it records as steps; the results come from the stored record
// (analysis.hpp), as `navcal analyze imu` computes them from the export.
#include "navcal/server/jobs/table_procedures.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "navcal/core/orientation.hpp"
#include "navcal/server/jobs/phases.hpp"

namespace navcal::server::jobs {
namespace {

// Device time of one rate step: accelerate (and brake), settle, record.
double rate_step_s(double rate_dps, double min_record_s, double settle_s, double accel_dps2) {
  const double turns = turns_for(rate_dps, min_record_s);
  return 2 * rate_dps / accel_dps2 + settle_s + turns * 360.0 / rate_dps;
}

// Device time of one dwell: a quarter turn of positioning at 30 °/s, settle, record.
double dwell_s(double settle_s, double dwell) { return 3.0 + 2.0 + settle_s + dwell; }

constexpr const char* kSixPositions[] = {"+x", "-x", "+y", "-y", "+z", "-z"};

/// Runs rate steps at ± each rate with each orientation up, in turn.
void rate_steps(ProcedureContext& ctx, Item item, const std::vector<std::string>& orientations,
                const std::vector<double>& rates, double min_record_s, double settle_s, double accel_dps2,
                const PhaseProgress& progress) {
  double total = 0;
  for (double r : rates) total += 2 * rate_step_s(r, min_record_s, settle_s, accel_dps2);
  total *= static_cast<double>(orientations.size());
  double done = 0;
  for (const auto& orient : orientations) {
    progress(done / total, "mounting the terminal " + orient + " up");
    mount_phase(ctx, orient);
    for (double r : rates) {
      const double step_s = rate_step_s(r, min_record_s, settle_s, accel_dps2);
      for (double sign : {+1.0, -1.0}) {
        RateStep s{item, orient, sign * r, turns_for(r, min_record_s), settle_s, accel_dps2};
        rate_step_phase(ctx, s, [&](double f, const std::string& m) { progress((done + f * step_s) / total, m); });
        done += step_s;
      }
    }
  }
  ctx.table().stop_all();
}

bool covers_every_axis(const std::vector<std::string>& orientations) {
  std::set<int> axes;
  for (const auto& o : orientations) axes.insert(core::vertical_body_axis(*core::parse_axis_up(o)));
  return axes.size() == 3;
}

}  // namespace

double planned_device_s(Item item, const JobRequest& req) {
  switch (item) {
    case Item::ScaleFactor: {
      const auto& p = req.scale_factor;
      double t = 0;
      for (double r : p.rates_dps) t += 2 * rate_step_s(r, p.min_record_s, p.settle_s, p.accel_dps2);
      return t * static_cast<double>(p.orientations.size());
    }
    case Item::Misalignment: {
      if (misalignment_shares_scale_factor_steps(req)) return 0;
      const auto& p = req.misalignment;
      double t = 0;
      for (double r : p.rates_dps) t += 2 * rate_step_s(r, p.min_record_s, p.settle_s, p.accel_dps2);
      return 3 * t;
    }
    case Item::Bias: return 4 * dwell_s(req.bias.settle_s, req.bias.dwell_s);
    case Item::Accel: return 6 * dwell_s(req.accel.settle_s, req.accel.dwell_s);
    case Item::BiasStability: return dwell_s(req.bias_stability.settle_s, req.bias_stability.duration_s);
    default: return 0;
  }
}

bool misalignment_shares_scale_factor_steps(const JobRequest& req) {
  return req.has(Item::ScaleFactor) && req.scale_factor.rates_dps.size() >= 2 &&
         covers_every_axis(req.scale_factor.orientations);
}

void run_scale_factor(ProcedureContext& ctx, const ScaleFactorParams& p, const PhaseProgress& progress) {
  rate_steps(ctx, Item::ScaleFactor, p.orientations, p.rates_dps, p.min_record_s, p.settle_s, p.accel_dps2, progress);
}

void run_misalignment(ProcedureContext& ctx, const MisalignmentParams& p, const PhaseProgress& progress) {
  rate_steps(ctx, Item::Misalignment, {"+x", "+y", "+z"}, p.rates_dps, p.min_record_s, p.settle_s, p.accel_dps2, progress);
}

void run_bias(ProcedureContext& ctx, const BiasParams& p, const PhaseProgress& progress) {
  progress(0, "mounting the terminal " + p.orientation + " up");
  mount_phase(ctx, p.orientation);
  const double each = dwell_s(p.settle_s, p.dwell_s);
  for (int k = 0; k < 4; ++k) {
    Dwell d;
    d.item = Item::Bias;
    d.kind = core::TurntableTest::FourPosition;
    d.orientation = p.orientation;
    d.heading_deg = std::fmod(p.first_heading_deg + 90.0 * k, 360.0);
    d.settle_s = p.settle_s;
    d.dwell_s = p.dwell_s;
    dwell_phase(ctx, d, [&](double f, const std::string& m) { progress((k + f) * each / (4 * each), m); });
  }
  ctx.table().stop_all();
}

void run_bias_stability(ProcedureContext& ctx, const BiasStabilityParams& p, const PhaseProgress& progress) {
  progress(0, "mounting the terminal " + p.orientation + " up");
  mount_phase(ctx, p.orientation);
  Dwell d;
  d.item = Item::BiasStability;
  d.kind = core::TurntableTest::Static;
  d.orientation = p.orientation;
  d.heading_deg = p.heading_deg;
  d.settle_s = p.settle_s;
  d.dwell_s = p.duration_s;
  dwell_phase(ctx, d, progress);
  ctx.table().stop_all();
}

void run_accel(ProcedureContext& ctx, const AccelParams& p, const PhaseProgress& progress) {
  const double each = dwell_s(p.settle_s, p.dwell_s);
  for (int k = 0; k < 6; ++k) {
    const std::string orient = kSixPositions[k];
    progress(k / 6.0, "mounting the terminal " + orient + " up");
    mount_phase(ctx, orient);
    Dwell d;
    d.item = Item::Accel;
    d.kind = core::TurntableTest::SixPosition;
    d.orientation = orient;
    d.heading_deg = p.heading_deg;
    d.settle_s = p.settle_s;
    d.dwell_s = p.dwell_s;
    dwell_phase(ctx, d, [&](double f, const std::string& m) { progress((k + f) * each / (6 * each), m); });
  }
  ctx.table().stop_all();
}

}  // namespace navcal::server::jobs
