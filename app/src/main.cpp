// navcal — the executable: subcommands serve, token, user, version.
#include <spdlog/spdlog.h>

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

#include "navcal/core/units.hpp"
#include "navcal/db/database.hpp"
#include "navcal/drivers/emulators/virtual_station.hpp"
#include "navcal/server/auth.hpp"
#include "navcal/server/event_bus.hpp"
#include "navcal/server/jobs/job_service.hpp"
#include "navcal/server/jobs/station.hpp"
#include "navcal/server/jobs/virtual_station_entry.hpp"
#include "navcal/server/server.hpp"
#include "navcal/server/version.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

constexpr const char* kUsage = R"(navcal — calibration service for GNSS/INS integrated navigation terminals

Usage:
  navcal serve [--listen HOST:PORT] [--data-dir DIR] [--web-root DIR]
               [--virtual-speed N] [--virtual-terminal FILE] [--virtual-latitude-deg DEG]
               [--no-virtual-station]
      Start the service (default http://127.0.0.1:8080, data in ./data) with the
      virtual station "virtual-1" running at N× real time (default 1).
  navcal token create --data-dir DIR --role operator|reviewer|admin [--name NAME]
      Create an API bearer token (printed once; stored hashed).
  navcal user add --data-dir DIR --username NAME --role operator|reviewer|admin
      Create a user with a random password (printed once; stored hashed).
  navcal version
)";

// Default error model of the virtual terminal: a tactical-grade gyro triad.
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

/// --name value pairs after the subcommand words; flags without a value map to "".
std::map<std::string, std::string> parse_flags(int argc, char** argv, int first,
                                               const std::vector<std::string>& with_value,
                                               const std::vector<std::string>& without_value) {
  std::map<std::string, std::string> out;
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    std::string value;
    bool inline_value = false;
    if (auto eq = a.find('='); a.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = a.substr(eq + 1);
      a = a.substr(0, eq);
      inline_value = true;
    }
    if (std::find(with_value.begin(), with_value.end(), a) != with_value.end()) {
      if (!inline_value) {
        if (i + 1 >= argc) throw UsageError(a + " needs a value");
        value = argv[++i];
      }
      out[a] = value;
    } else if (std::find(without_value.begin(), without_value.end(), a) != without_value.end() && !inline_value) {
      out[a] = "";
    } else {
      throw UsageError("unknown option '" + a + "'");
    }
  }
  return out;
}

double parse_double(const std::string& flag, const std::string& v) {
  try {
    std::size_t used = 0;
    double d = std::stod(v, &used);
    if (used != v.size() || !std::isfinite(d)) throw std::invalid_argument(v);
    return d;
  } catch (const std::exception&) {
    throw UsageError(flag + " needs a number, got '" + v + "'");
  }
}

std::pair<std::string, int> parse_listen(const std::string& v) {
  auto colon = v.rfind(':');
  if (colon == std::string::npos || colon == 0) throw UsageError("--listen needs HOST:PORT, got '" + v + "'");
  std::string host = v.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = -1;
  try {
    std::size_t used = 0;
    port = std::stoi(v.substr(colon + 1), &used);
    if (used != v.size() - colon - 1) port = -1;
  } catch (const std::exception&) {
  }
  if (port < 0 || port > 65535) throw UsageError("--listen port must be 0…65535, got '" + v.substr(colon + 1) + "'");
  return {host, port};
}

std::shared_ptr<navcal::db::Database> open_db(const fs::path& data_dir) {
  std::error_code ec;
  fs::create_directories(data_dir, ec);
  if (ec) throw std::runtime_error("cannot create the data directory " + data_dir.string() + ": " + ec.message());
  return navcal::db::Database::open((data_dir / "navcal.db").string());
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError("cannot read " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int cmd_serve(int argc, char** argv) {
  using namespace navcal;
  auto f = parse_flags(argc, argv, 2,
                       {"--listen", "--data-dir", "--web-root", "--virtual-speed", "--virtual-terminal", "--virtual-latitude-deg"},
                       {"--no-virtual-station"});
  auto [host, port] = parse_listen(f.count("--listen") ? f["--listen"] : "127.0.0.1:8080");
  const fs::path data_dir = f.count("--data-dir") ? f["--data-dir"] : "data";
  const std::string web_root = f.count("--web-root") ? f["--web-root"] : NAVCAL_DEFAULT_WEB_ROOT;
  const double speed = f.count("--virtual-speed") ? parse_double("--virtual-speed", f["--virtual-speed"]) : 1.0;
  if (!(speed >= 0.001 && speed <= 10000)) throw UsageError("--virtual-speed must be within 0.001…10000");
  const double lat_deg = f.count("--virtual-latitude-deg") ? parse_double("--virtual-latitude-deg", f["--virtual-latitude-deg"]) : 39.9;
  if (!(std::abs(lat_deg) <= 89.0)) throw UsageError("--virtual-latitude-deg must be within ±89°");

  // Block the shutdown signals in every thread; the main thread waits for them.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  auto db = open_db(data_dir);
  server::EventBus events;
  server::Auth auth(db);
  server::jobs::JobService jobs(db, events);

  std::unique_ptr<drivers::emulators::VirtualStation> vs;
  if (!f.count("--no-virtual-station")) {
    drivers::emulators::VirtualStationConfig vc;
    vc.speed = speed;
    vc.latitude_rad = core::deg_to_rad(lat_deg);
    const std::string model = f.count("--virtual-terminal") ? read_file(f["--virtual-terminal"]) : kDefaultVirtualTerminal;
    try {
      vc.terminal = drivers::emulators::virtual_terminal_config_from_json(model);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--virtual-terminal ") + (f.count("--virtual-terminal") ? f["--virtual-terminal"] : "(default)") + ": " + e.what());
    }
    vs = std::make_unique<drivers::emulators::VirtualStation>(vc);
    vs->start();
    jobs.add_station(server::jobs::virtual_station_entry(*vs));
    spdlog::info("virtual station {}: turntable caltt-3 at {}, terminal gtimu-tcp at {}, {}× real time",
                 vc.id, vs->turntable_endpoint(), vs->terminal_endpoint(), speed);
  }

  server::ServerConfig sc;
  sc.host = host;
  sc.port = port;
  sc.web_root = web_root;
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
  if (vs) vs->stop();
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
  } catch (const std::exception& e) {
    std::cerr << "navcal: " << e.what() << std::endl;
    return 1;
  }
}
