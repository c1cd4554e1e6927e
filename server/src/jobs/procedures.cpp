#include "navcal/server/jobs/procedures.hpp"

#include <algorithm>
#include <array>

#include "navcal/server/jobs/appearance.hpp"
#include "navcal/server/jobs/road.hpp"
#include "navcal/server/jobs/simulator_procedures.hpp"
#include "navcal/server/jobs/table_procedures.hpp"

namespace navcal::server::jobs {
namespace {

std::vector<Device> nothing(const JobRequest&) { return {}; }
std::vector<Device> on_the_table(const JobRequest&) {
  return {Device::Turntable, Device::TerminalStream};
}
/// A simulator item. Position and attitude by the road method take no device,
/// nor attitude that position's runs give.
template <Item I>
std::vector<Device> on_the_simulator(const JobRequest& req) {
  if (is_road(req, I) || (I == Item::Attitude && attitude_shares_position_runs(req))) return {};
  return {Device::Simulator, Device::TerminalControl, Device::TerminalStream};
}

template <Item I>
double table_s(const JobRequest& req) { return planned_device_s(I, req); }
template <Item I>
double simulator_s(const JobRequest& req) {
  return is_road(req, I) ? 0.0 : planned_simulator_s(I, req);  // the drive happened elsewhere
}
double no_device_time(const JobRequest&) { return 0.0; }

const std::array<Procedure, 10> kProcedures{{
    {Item::Appearance, nothing, no_device_time,
     [](ProcedureContext& ctx, const JobRequest&, const SimulatorImu&, const PhaseProgress& p) { run_appearance(ctx, p); }},
    {Item::ScaleFactor, on_the_table, table_s<Item::ScaleFactor>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu&, const PhaseProgress& p) {
       run_scale_factor(ctx, req.scale_factor, p);
     }},
    {Item::Bias, on_the_table, table_s<Item::Bias>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu&, const PhaseProgress& p) { run_bias(ctx, req.bias, p); }},
    {Item::Misalignment,
     [](const JobRequest& req) {
       // With the scale-factor steps over every axis, it records nothing of its own.
       return misalignment_shares_scale_factor_steps(req) ? std::vector<Device>{} : on_the_table(req);
     },
     table_s<Item::Misalignment>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu&, const PhaseProgress& p) {
       if (!misalignment_shares_scale_factor_steps(req)) run_misalignment(ctx, req.misalignment, p);
     }},
    {Item::Velocity, on_the_simulator<Item::Velocity>, simulator_s<Item::Velocity>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu& imu, const PhaseProgress& p) {
       run_velocity(ctx, req, imu(), p);
     }},
    {Item::Position, on_the_simulator<Item::Position>, simulator_s<Item::Position>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu& imu, const PhaseProgress& p) {
       if (is_road(req, Item::Position)) run_road(ctx, req, Item::Position, p);
       else run_position(ctx, req, imu(), p);
     }},
    {Item::Attitude, on_the_simulator<Item::Attitude>, simulator_s<Item::Attitude>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu& imu, const PhaseProgress& p) {
       if (is_road(req, Item::Attitude)) run_road(ctx, req, Item::Attitude, p);
       else run_attitude(ctx, req, imu(), p);
     }},
    {Item::OutageHold, on_the_simulator<Item::OutageHold>, simulator_s<Item::OutageHold>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu& imu, const PhaseProgress& p) {
       run_outage_hold(ctx, req, imu(), p);
     }},
    {Item::Accel, on_the_table, table_s<Item::Accel>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu&, const PhaseProgress& p) { run_accel(ctx, req.accel, p); }},
    {Item::BiasStability, on_the_table, table_s<Item::BiasStability>,
     [](ProcedureContext& ctx, const JobRequest& req, const SimulatorImu&, const PhaseProgress& p) {
       run_bias_stability(ctx, req.bias_stability, p);
     }},
}};

}  // namespace

std::string_view to_string(Device d) {
  switch (d) {
    case Device::Turntable: return "turntable";
    case Device::TerminalStream: return "terminal stream";
    case Device::TerminalControl: return "terminal control link";
    case Device::Simulator: return "simulator";
  }
  return "device";
}

bool station_has(const Station& s, Device d) {
  switch (d) {
    case Device::Turntable: return static_cast<bool>(s.make_turntable);
    case Device::TerminalStream: return static_cast<bool>(s.make_terminal);
    case Device::TerminalControl: return static_cast<bool>(s.make_terminal_control);
    case Device::Simulator: return static_cast<bool>(s.make_simulator);
  }
  return false;
}

const Procedure& procedure_of(Item item) {
  const auto it = std::find_if(kProcedures.begin(), kProcedures.end(), [&](const Procedure& p) { return p.item == item; });
  if (it == kProcedures.end()) throw std::logic_error("no procedure for item " + std::string(to_string(item)));
  return *it;
}

std::vector<MissingDevices> missing_devices(const Station& station, const JobRequest& req) {
  std::vector<MissingDevices> out;
  for (const Item item : run_order(req)) {
    MissingDevices m{item, {}};
    for (const Device d : procedure_of(item).needs(req))
      if (!station_has(station, d)) m.devices.push_back(d);
    if (!m.devices.empty()) out.push_back(std::move(m));
  }
  return out;
}

}  // namespace navcal::server::jobs
