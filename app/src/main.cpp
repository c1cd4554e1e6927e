// navcal — the executable: subcommands serve, token, user, export, scenario, analyze, convert, version.
#include <spdlog/spdlog.h>

#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "navcal/app/stations.hpp"
#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"
#include "navcal/server/auth.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/server/server.hpp"
#include "navcal/server/version.hpp"
#include "navcal/server/webhooks/dispatcher.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace navcal::cli;

namespace {

constexpr const char* kUsage = R"(navcal — calibration service for GNSS/INS integrated navigation terminals

Usage:
  navcal serve [--listen HOST:PORT] [--data-dir DIR] [--web-root DIR]
               [--virtual-speed N] [--virtual-terminal FILE] [--virtual-latitude-deg DEG]
               [--virtual-stations N | --no-virtual-station] [--stations FILE]
               [--max-upload-mb N]
      Start the service (default http://127.0.0.1:8080, data in ./data) with the
      virtual station "virtual-1" running at N× real time (default 1);
      --virtual-stations N runs N independent ones, "virtual-1" … "virtual-N"
      (each its own devices, clock and queue; terminal seeds differ by one).
      --stations FILE adds the hardware stations of a JSON file (README:
      "Hardware stations"); with it, virtual stations run only when
      --virtual-stations is given.
      --max-upload-mb caps a road-test log upload (default 256 MiB).
  navcal token create --data-dir DIR --role operator|reviewer|admin [--name NAME]
      Create an API bearer token (printed once; stored hashed).
  navcal user add --data-dir DIR --username NAME --role operator|reviewer|admin
      Create a user with a random password (printed once; stored hashed).
  navcal export record --data-dir DIR --job ID [--out FILE]
      Write a job's raw turntable record (the layout of `navcal analyze imu`) to
      FILE or standard output.
  navcal scenario --scenario S.json --rate-hz 200 --out truth.csv
                  [--imu imu.csv [--imu-errors E.json] [--seed N]] [--json]
      Truth trajectory of a scenario (one row per epoch from the start; columns
      gps_week, gps_tow_s, lat_deg, lon_deg, height_m, ve_mps, vn_mps, vu_mps,
      heading_deg, pitch_deg, roll_deg) and optionally its synthetic IMU
      (gps_week, gps_tow_s, gyro_x_dps … accel_z_mps2; mean rates over each interval).
      S.json: {"start": {"gps_week", "gps_tow_s"},
               "initial": {"lat_deg", "lon_deg", "height_m", "speed_mps",
                           "roll_deg", "pitch_deg", "heading_deg"},
               "segments": [{"type": "accelerate|roll|pitch|heading",
                             "duration_s", "change", "turns"?}]}
        change: m/s (accelerate) or degrees (750 = two turns + 30°); a pitch
        reaching ±90° is refused.
      E.json (every field optional, 0 when absent; "seed" optional, --seed wins):
        {"seed": N,
         "gyro":  {"scale_factor_ppm": [x,y,z], "bias_dph": [x,y,z],
                   "misalignment_arcsec": {"yx","zx","xy","zy","xz","yz"},
                   "arw_dpsh", "bias_white_dph", "scale_factor_white_ppm",
                   "misalignment_white_arcsec", "bias_instability_dph",
                   "bias_instability_tau_s", "rrw_dphsh"},
         "accel": {"scale_factor_ppm": [x,y,z], "bias_mg": [x,y,z],
                   "misalignment_arcsec": {…}, "vrw_mpsh" (m/s/√h), "bias_white_mg",
                   "scale_factor_white_ppm", "misalignment_white_arcsec",
                   "bias_instability_mg", "bias_instability_tau_s",
                   "random_walk_mpssh" (m/s²/√h)}}
        *_white_* are per-sample standard deviations (Table 1); misalignment
        "yx" couples rotation / force along X into sensor Y.
  navcal analyze imu --input R.csv --latitude DEG [--height M] [--gravity MPS2] [--json]
      Turntable raw record (time_s, step, test, orientation, heading_deg, rate_dps,
      gyro_{x,y,z}_dps, accel_{x,y,z}_mps2) → gyro.scale_factor.{x,y,z}
      {K, K_error_ppm, nonlinearity_ppm, asymmetry_ppm, U_ppm, k}, gyro.bias_dph,
      gyro.misalignment_arcsec, accel.bias_mps2, accel.scale_factor
      {K, K_error_ppm, U_ppm, k}, accel.misalignment_arcsec ({value, U, k}), each
      present when the record holds the steps it needs ("notes" says why not).
  navcal analyze allan --input R.csv --column NAME [--step NAME] [--smoothing-s 10]
                       [--spacing octave|decade|all] [--confidence 0.683] [--json]
      Overlapping Allan deviation of one column (time from time_s or
      gps_week + gps_tow_s): tau_s, adev, adev_low, adev_high (column unit),
      angle_random_walk_dpsh, bias_instability_dph, rate_random_walk_dphsh,
      bias_stability_dph {value, smoothing_s, U, k} (for *_dps / *_radps columns;
      other columns: random_walk, bias_instability, rate_random_walk,
      bias_stability in the column's unit).
  navcal analyze nav --truth T.csv --terminal R1 [--terminal R2 …]
                     [--format auto|gpfpd|inspvax|sbg|nmea|csv] [--sbg-week W] [U…] [--json]
      Terminal vs truth: runs[] {epochs, rejected_lines, error_frame, position,
      velocity, attitude, time_offset_s}; precision {position_m, velocity_mps,
      attitude_deg} with two or more terminals. Each deviation and precision
      comes with *_U_<unit>, *_k and *_budget (the components). Position errors
      are split into east/north/up (and horizontal/vertical) in the local-level
      ENU frame at each epoch's reference position (error_frame "local_level").
      An sbgCenter export has GPS seconds of week only: it takes the GPS week of
      the record it is compared with (the week that puts the two spans over each
      other; refused, naming both spans, when none does), or --sbg-week W.
  navcal analyze outage --truth T.csv --terminal R [--cut-tow S] [--at 60,600,3600]
                        [--format …] [--sbg-week W] [U…] [--json]
      Hold after a GNSS cut (found from the inertial-only status when not given):
      cut_tow_s, hold[] {after_s, error_3d_m, horizontal_m, vertical_m, rms_3d_m,
      max_3d_m, error_3d_U_m, error_3d_k}; horizontal and vertical in the local
      level at the reference position of t_cut + T.
  navcal analyze road --reference REF --terminal DUT [--lever-arm E,N,U]
                      [--lever-arm-body X,Y,Z] [--format …] [--reference-format …]
                      [--sbg-week W] [--error-frame local|station] [U…] [--json]
      Road test: formulas (3) and (6), the run fields of `nav`, and a warning
      under 1200 aligned points. (3) is a 3-D distance, the same in the
      station-centred frame of §7.2.5.2 as in any other; the east/north/up and
      horizontal/vertical split is in the local level at each reference epoch,
      or fixed at the station with --error-frame station. Lever arms [m]: the
      terminal's output point relative to the reference's, as a fixed E,N,U
      offset (--lever-arm) and/or in the reference's body axes (forward, left,
      up; --lever-arm-body, turned with the reference attitude).
      U… (nav, outage, road): the Type B inputs of the budgets, standard
      uncertainties (1σ), one value or three per axis: --u-position M[,M,M]
      (reference, E,N,U), --u-velocity MPS[,…], --u-attitude-deg DEG[,…]
      (heading, pitch, roll), --u-time-tag-s S, --u-lever-arm M (each component);
      --batches N (Type A batch means, default 10).
      --gpfpd-status N=SOLUTION[,…] (nav, outage, road, convert): replace entries of
      the $GPFPD status-nibble map (N a hex digit; SOLUTION none, unknown,
      inertial, single, dgnss, rtk-float, rtk-fixed) for a terminal whose manual
      reads the nibble otherwise.
  navcal emulate turntable --listen HOST:PORT [--speed N] [--watchdog-ms MS] [--seed N]
      The virtual rate table alone: a CALTT-3 Modbus TCP server (three axes,
      acceleration-limited servos, gimbal kinematics) for any client; its watchdog
      runs on wall-clock time. Port 0 picks a free port (printed). Until SIGINT/SIGTERM.
  navcal emulate simulator --listen HOST:PORT [--imu-listen HOST:PORT | --no-imu-port] [--speed N]
      The virtual GNSS/INS joint simulator alone: a GSIM/1 server (one JSON object
      per line: LOAD a scenario, IMU_CONFIG, GNSS_CONFIG, ARM, RUN, STOP, SIGNAL,
      POWER, GET_TIME, SUBSCRIBE to the 200 Hz truth and 1 PPS) and the simulated
      IMU's output ("cable") port, paced at its baud rate. Until SIGINT/SIGTERM.
  navcal emulate terminal --listen HOST:PORT [--speed N] [--rate-hz 100] [--latitude-deg 39.9]
                          [--height-m M] [--errors E.json] [--mount +z] [--heading-deg 90] [--seed N]
      The virtual terminal alone, level and at rest on the bench (plate x at
      --heading-deg from north, the body axis --mount up): $GTIMU, $GPFPD or
      #INSPVAXA, "\r\n" terminated, to every TCP client, and its SDK control port
      ($NCSDK: IMU INTERNAL/EXTERNAL, OUTPUT format and rate, STATUS, RESET);
      --errors takes the --virtual-terminal model and settings.
  navcal convert --from auto|gpfpd|inspvax|sbg|nmea|csv --to csv IN OUT [--imu-out FILE]
      Any supported record → navcal CSV, one row per epoch, with the columns the
      record carries and `solution` (none, single, dgnss, rtk-float, rtk-fixed,
      inertial) when it gives one, so that `analyze outage` finds the cut in the
      converted record; damaged lines give no row and are counted on stderr.
  navcal version

Exit status: 0 success, 2 bad usage or bad input (the message names the file,
line and field), 1 anything else.
)";

// Default error model of the virtual terminal: a tactical-grade gyro triad (its
// accelerometers are ideal: no "accel" terms are given).
// It is the virtual station's published validation truth (GET /api/v1/stations/virtual-1).
constexpr const char* kDefaultVirtualTerminal = R"({
  "seed": 1,
  "gyro": {
    "scale_factor_ppm": [120.0, -80.0, 45.0],
    "bias_dph": [0.5, -0.3, 0.8],
    "misalignment_arcsec": {"yx": 20.0, "zx": -15.0, "xy": 10.0, "zy": 25.0, "xz": -30.0, "yz": 12.0},
    "arw_dpsh": 0.05
  }
})";

int cmd_serve(int argc, char** argv) {
  using namespace navcal;
  auto f = parse_flags(argc, argv, 2,
                       {"--listen", "--data-dir", "--web-root", "--virtual-speed", "--virtual-terminal", "--virtual-latitude-deg",
                        "--virtual-stations", "--max-upload-mb", "--stations"},
                       {"--no-virtual-station"});
  auto [host, port] = parse_listen(f.count("--listen") ? f["--listen"] : "127.0.0.1:8080");
  const fs::path data_dir = f.count("--data-dir") ? f["--data-dir"] : "data";
  const std::string web_root = f.count("--web-root") ? f["--web-root"] : NAVCAL_DEFAULT_WEB_ROOT;
  const double speed = f.count("--virtual-speed") ? parse_double("--virtual-speed", f["--virtual-speed"]) : 1.0;
  if (!(speed >= 0.001 && speed <= 10000)) throw UsageError("--virtual-speed must be within 0.001…10000");
  const double lat_deg = f.count("--virtual-latitude-deg") ? parse_double("--virtual-latitude-deg", f["--virtual-latitude-deg"]) : 39.9;
  if (!(std::abs(lat_deg) <= 89.0)) throw UsageError("--virtual-latitude-deg must be within ±89°");
  int n_virtual = 1;
  if (f.count("--virtual-stations")) {
    const double n = parse_double("--virtual-stations", f["--virtual-stations"]);
    if (!(n >= 1 && n <= 64 && n == std::floor(n))) throw UsageError("--virtual-stations must be a whole number within 1…64");
    n_virtual = static_cast<int>(n);
  }
  double upload_mb = 256;
  if (f.count("--max-upload-mb")) {
    upload_mb = parse_double("--max-upload-mb", f["--max-upload-mb"]);
    if (!(upload_mb >= 1 && upload_mb <= 4096 && upload_mb == std::floor(upload_mb)))
      throw UsageError("--max-upload-mb must be a whole number of MiB within 1…4096");
  }
  std::vector<std::shared_ptr<server::jobs::Station>> hardware;
  if (f.count("--stations")) {
    try {
      hardware = app::hardware_stations_from_json(read_file(f["--stations"]));
    } catch (const std::invalid_argument& e) {
      throw UsageError("--stations " + f["--stations"] + ": " + e.what());
    }
  }
  const bool run_virtual = !f.count("--no-virtual-station") && (!f.count("--stations") || f.count("--virtual-stations"));
  if (f.count("--no-virtual-station") && f.count("--virtual-stations"))
    throw UsageError("--no-virtual-station and --virtual-stations exclude each other");

  // Block the shutdown signals in every thread; the main thread waits for them.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  auto db = open_db(data_dir);
  server::EventBus events;
  server::Auth auth(db);
  // Before the job service, so that no state change goes unseen; deliveries left
  // pending by the last run are sent when due.
  server::webhooks::Dispatcher webhooks(db, events);
  webhooks.start();
  server::jobs::JobService jobs(db, events);

  std::unique_ptr<app::VirtualStations> virtual_stations;
  for (auto& h : hardware) {
    std::string devices;
    for (const auto& d : h->devices) devices += (devices.empty() ? "" : ", ") + d.kind + " " + d.protocol + " at " + d.endpoint;
    spdlog::info("hardware station {}: {}", h->id, devices);
    jobs.add_station(h);
  }
  if (run_virtual) {
    drivers::emulators::VirtualStationConfig vc;
    vc.speed = speed;
    vc.latitude_rad = core::deg_to_rad(lat_deg);
    // A virtual clock that ran ahead of real time before a restart goes on from
    // where the record stopped, so no job's record sees time go backwards.
    vc.clock_not_before_ns = db::SampleStore(db).latest_time_ns() + 1'000'000'000;
    const std::string model = f.count("--virtual-terminal") ? read_file(f["--virtual-terminal"]) : kDefaultVirtualTerminal;
    try {
      vc.terminal = drivers::emulators::virtual_terminal_config_from_json(model);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--virtual-terminal ") + (f.count("--virtual-terminal") ? f["--virtual-terminal"] : "(default)") + ": " + e.what());
    }
    virtual_stations = std::make_unique<app::VirtualStations>(n_virtual, vc);
    virtual_stations->start();
    for (std::size_t i = 0; i < virtual_stations->size(); ++i) {
      auto& vs = virtual_stations->at(i);
      spdlog::info("virtual station {}: turntable caltt-3 at {}, terminal at {}, simulator gsim-1 at {}, {}× real time",
                   vs.config().id, vs.turntable_endpoint(), vs.terminal_endpoint(), vs.simulator_endpoint(), speed);
    }
    for (auto& entry : virtual_stations->entries()) jobs.add_station(std::move(entry));
  }

  server::ServerConfig sc;
  sc.host = host;
  sc.port = port;
  sc.web_root = web_root;
  sc.max_upload_bytes = static_cast<std::size_t>(upload_mb) << 20;
  server::Server srv(sc, db, jobs, events, auth);
  srv.start();

  const std::string shown_host = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  std::cout << "navcal: listening on http://" << shown_host << ":" << srv.port() << std::endl;
  if (auto pw = auth.ensure_first_admin()) {
    std::cout << "navcal: first admin created: username admin password " << *pw << " (shown once)" << std::endl;
  }
  if (!fs::exists(fs::path(web_root) / "index.html"))
    std::cout << "navcal: the web UI is not built at " << web_root << " (npm --prefix web ci && npm --prefix web run build)" << std::endl;

  int sig = 0;
  sigwait(&sigs, &sig);
  std::cout << "navcal: shutting down (signal " << sig << ")" << std::endl;
  srv.stop();
  jobs.shutdown();  // a running job is interrupted; its devices are left safe
  webhooks.stop();  // after the jobs' last state changes are queued
  if (virtual_stations) virtual_stations->stop();
  return 0;
}

int cmd_token(int argc, char** argv) {
  if (argc < 3 || std::string(argv[2]) != "create") throw UsageError("usage: navcal token create --data-dir DIR --role ROLE [--name NAME]");
  auto f = parse_flags(argc, argv, 3, {"--data-dir", "--role", "--name"}, {});
  if (!f.count("--role")) throw UsageError("token create needs --role operator|reviewer|admin");
  auto db = open_db(f.count("--data-dir") ? f["--data-dir"] : "data");
  navcal::server::Auth auth(db);
  try {
    std::cout << auth.create_token(f.count("--name") ? f["--name"] : "cli-" + f["--role"], f["--role"]) << std::endl;
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return 0;
}

int cmd_user(int argc, char** argv) {
  if (argc < 3 || std::string(argv[2]) != "add") throw UsageError("usage: navcal user add --data-dir DIR --username NAME --role ROLE");
  auto f = parse_flags(argc, argv, 3, {"--data-dir", "--username", "--role"}, {});
  if (!f.count("--username") || !f.count("--role")) throw UsageError("user add needs --username and --role");
  auto db = open_db(f.count("--data-dir") ? f["--data-dir"] : "data");
  navcal::server::Auth auth(db);
  try {
    const std::string password = navcal::server::Auth::random_password();
    auth.create_user(f["--username"], password, f["--role"]);
    std::cout << "user " << f["--username"] << " (" << f["--role"] << ") password " << password << " (shown once)" << std::endl;
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string cmd = argc > 1 ? argv[1] : "";
    if (cmd == "serve") return cmd_serve(argc, argv);
    if (cmd == "token") return cmd_token(argc, argv);
    if (cmd == "user") return cmd_user(argc, argv);
    if (cmd == "export") return navcal::cli::cmd_export(argc, argv);
    if (cmd == "scenario") return navcal::cli::cmd_scenario(argc, argv);
    if (cmd == "analyze") return navcal::cli::cmd_analyze(argc, argv);
    if (cmd == "emulate") return navcal::cli::cmd_emulate(argc, argv);
    if (cmd == "convert") return navcal::cli::cmd_convert(argc, argv);
    if (cmd == "version" || cmd == "--version") {
      std::cout << "navcal " << navcal::server::version() << std::endl;
      return 0;
    }
    if (cmd == "help" || cmd == "--help" || cmd == "-h") {
      std::cout << kUsage;
      return 0;
    }
    std::cerr << (cmd.empty() ? "navcal: no command given\n\n" : "navcal: unknown command '" + cmd + "'\n\n") << kUsage;
    return 2;
  } catch (const UsageError& e) {
    std::cerr << "navcal: " << e.what() << "\n(see navcal help)" << std::endl;
    return 2;
  } catch (const InputError& e) {
    std::cerr << "navcal: " << e.what() << std::endl;
    return 2;
  } catch (const navcal::drivers::formats::ScenarioJsonError& e) {  // a scenario or error-model file
    std::cerr << "navcal: " << e.what() << std::endl;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "navcal: " << e.what() << std::endl;
    return 1;
  }
}
