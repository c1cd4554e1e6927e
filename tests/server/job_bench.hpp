#pragma once
// The job service on the in-process virtual station, for the job tests: a SQLite
// file in a temporary directory, the station's devices on loopback (real Modbus
// TCP, real terminal TCP stream), and the runner.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "navcal/core/imu_error_model.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/app/stations.hpp"

namespace navcal::jobtest {

struct JobBench {
  /// `speed`: virtual seconds per real second; `gyro`: the virtual terminal's truth.
  /// `adjust` changes the station entry before it is registered (e.g. takes its environment sensor away).
  /// `configure` changes the virtual station's configuration before it starts (e.g. the terminal's lever arm).
  JobBench(double speed, core::GyroErrorModel gyro, double latitude_deg = 39.9, core::AccelErrorModel accel = {},
           const std::function<void(server::jobs::Station&)>& adjust = {},
           const std::function<void(drivers::emulators::VirtualStationConfig&)>& configure = {}) {
    dir = std::filesystem::temp_directory_path() /
          ("navcal-jobtest-" + std::to_string(::getpid()) + "-" +
           std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    std::filesystem::create_directories(dir);
    db = db::Database::open((dir / "navcal.db").string());
    drivers::emulators::VirtualStationConfig vc;
    vc.speed = speed;
    vc.latitude_rad = core::deg_to_rad(latitude_deg);
    vc.terminal.imu.gyro = gyro;
    vc.terminal.imu.accel = accel;
    vc.terminal.seed = 7;
    if (configure) configure(vc);
    vs = std::make_unique<drivers::emulators::VirtualStation>(vc);
    vs->start();
    service = std::make_unique<server::jobs::JobService>(db, events);
    auto entry = app::virtual_station_entry(*vs);
    if (adjust) adjust(*entry);
    service->add_station(entry);
  }
  ~JobBench() {
    service->shutdown();
    vs->stop();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
  JobBench(const JobBench&) = delete;
  JobBench& operator=(const JobBench&) = delete;

  /// The job once it has left queued/running/awaiting_operator/analysing, or as it is when `limit` passes.
  nlohmann::json wait_finished(std::int64_t id, std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    for (;;) {
      nlohmann::json j = service->get(id);
      const std::string s = j["state"];
      if (s != "queued" && s != "running" && s != "analysing" && s != "awaiting_operator") return j;
      if (std::chrono::steady_clock::now() > deadline) return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }

  /// The inner axis's true rate (the emulator's own, not through the driver) [rad/s].
  double inner_rate_radps() { return vs->turntable().axis_truth(0).rate_radps; }

  /// Waits until `pred(inner rate)` holds or `limit` passes (wall time).
  template <class Pred>
  void wait_inner_rate(Pred pred, std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (!pred(inner_rate_radps()) && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }

  std::filesystem::path dir;
  std::shared_ptr<db::Database> db;
  server::EventBus events;
  std::unique_ptr<drivers::emulators::VirtualStation> vs;
  std::unique_ptr<server::jobs::JobService> service;
};

/// A tactical-grade gyro triad with every table-measured error term set: the
/// truth the table-item tests check their results against.
inline core::GyroErrorModel gyro_truth() {
  core::GyroErrorModel g;
  g.scale_factor_error = {150e-6, -90e-6, 60e-6};
  g.bias_radps = {core::dph_to_radps(2.0), core::dph_to_radps(-1.5), core::dph_to_radps(3.0)};
  g.misalignment_rad(1, 0) = core::arcsec_to_rad(60);   // yx
  g.misalignment_rad(2, 0) = core::arcsec_to_rad(-45);  // zx
  g.misalignment_rad(0, 1) = core::arcsec_to_rad(30);   // xy
  g.misalignment_rad(2, 1) = core::arcsec_to_rad(75);   // zy
  g.misalignment_rad(0, 2) = core::arcsec_to_rad(-90);  // xz
  g.misalignment_rad(1, 2) = core::arcsec_to_rad(36);   // yz
  g.arw_radpsqrts = core::dpsh_to_radpssqrt(0.01);
  return g;
}

}  // namespace navcal::jobtest
