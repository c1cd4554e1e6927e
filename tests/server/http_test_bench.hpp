#pragma once
// The services behind the HTTP side, in one process, for the route and server tests:
// a SQLite file in a temporary directory, the virtual station's devices on loopback,
// the job service with that station registered, the event bus and Auth.
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include <unistd.h>

#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/auth.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/app/stations.hpp"

namespace navcal::httptest {

/// A fresh temporary directory, removed with the object.
struct TempDir {
  explicit TempDir(const std::string& tag) {
    path = std::filesystem::temp_directory_path() /
           ("navcal-" + tag + "-" + std::to_string(::getpid()) + "-" +
            std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::filesystem::path path;
};

struct HttpBench {
  /// `speed`: the virtual station's clock rate (virtual seconds per real second).
  explicit HttpBench(const std::string& tag, double speed = 1.0) : dir(tag) {
    db = db::Database::open((dir.path / "navcal.db").string());
    drivers::emulators::VirtualStationConfig vc;
    vc.speed = speed;
    vc.latitude_rad = core::deg_to_rad(39.9);
    vc.terminal.seed = 11;
    vs = std::make_unique<drivers::emulators::VirtualStation>(vc);
    vs->start();
    service = std::make_unique<server::jobs::JobService>(db, events);
    service->add_station(app::virtual_station_entry(*vs));
    auth = std::make_unique<server::Auth>(db);
  }
  ~HttpBench() {
    service->shutdown();
    vs->stop();
  }
  HttpBench(const HttpBench&) = delete;
  HttpBench& operator=(const HttpBench&) = delete;

  TempDir dir;
  std::shared_ptr<db::Database> db;
  server::EventBus events;
  std::unique_ptr<drivers::emulators::VirtualStation> vs;
  std::unique_ptr<server::jobs::JobService> service;
  std::unique_ptr<server::Auth> auth;
};

/// A small valid job for the bench's station.
inline const char* kSmallJob =
    R"({"station":"virtual-1","items":["scale_factor"],)"
    R"("params":{"scale_factor":{"rates_dps":[10,20],"orientations":["+z"],"min_record_s":1,"settle_s":0}}})";

}  // namespace navcal::httptest
