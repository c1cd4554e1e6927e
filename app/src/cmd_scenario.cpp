// navcal scenario: the truth trajectory of a scenario file (and optionally its
// synthetic IMU) as navcal CSV, for the simulator method and for checking the
// service against independent tools.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>

#include "cli.hpp"
#include "cli_output.hpp"
#include "navcal/core/imu_synthesis.hpp"
#include "navcal/core/trajectory.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/formats/navcal_csv.hpp"
#include "navcal/drivers/formats/scenario_json.hpp"

namespace navcal::cli {

int cmd_scenario(int argc, char** argv) {
  auto f = parse_flags(argc, argv, 2, {"--scenario", "--rate-hz", "--out", "--imu", "--imu-errors", "--seed"}, {"--json"});
  if (!f.count("--scenario")) throw UsageError("scenario needs --scenario S.json");
  if (!f.count("--out")) throw UsageError("scenario needs --out truth.csv");
  if (f.count("--imu-errors") && !f.count("--imu")) throw UsageError("--imu-errors needs --imu imu.csv");
  const double rate_hz = f.count("--rate-hz") ? parse_double("--rate-hz", f["--rate-hz"]) : 200.0;
  if (!(rate_hz >= 1.0 && rate_hz <= 2000.0)) throw UsageError("--rate-hz must be within 1…2000 Hz");

  const std::string scen_path = f["--scenario"];
  const core::Scenario scenario = drivers::formats::scenario_from_json(read_file(scen_path), scen_path);

  std::optional<std::uint64_t> seed;
  core::ImuErrorModel model;  // all zero: the ideal IMU
  if (f.count("--imu-errors")) model = drivers::formats::imu_error_model_from_json(read_file(f["--imu-errors"]), f["--imu-errors"], seed);
  if (f.count("--seed")) {
    try {
      std::size_t used = 0;
      const unsigned long long v = std::stoull(f["--seed"], &used);
      if (used != f["--seed"].size() || f["--seed"].front() == '-') throw std::invalid_argument("");
      seed = v;
    } catch (const std::exception&) {
      throw UsageError("--seed needs a non-negative integer, got '" + f["--seed"] + "'");
    }
  }

  std::ofstream truth(f["--out"], std::ios::binary | std::ios::trunc);
  if (!truth) throw InputError("cannot write " + f["--out"]);
  std::ofstream imu;
  if (f.count("--imu")) {
    imu.open(f["--imu"], std::ios::binary | std::ios::trunc);
    if (!imu) throw InputError("cannot write " + f["--imu"]);
  }

  std::size_t count = 0;
  try {
    count = core::truth_epoch_count(scenario, rate_hz);
  } catch (const std::invalid_argument& e) {
    throw InputError(scen_path + ": " + e.what());
  }
  Progress progress("scenario", count, 200'000);
  std::string truth_buf, imu_buf;
  truth_buf.reserve(1 << 20);
  truth_buf.append(drivers::formats::kNavCsvHeader).push_back('\n');
  if (imu.is_open()) {
    imu_buf.reserve(1 << 20);
    imu_buf.append(drivers::formats::kImuCsvHeader).push_back('\n');
  }
  std::size_t epochs = 0, imu_rows = 0;
  core::TruthEpoch last{};
  auto flush = [&](bool force) {
    if (force || truth_buf.size() > (1u << 20)) {
      truth.write(truth_buf.data(), static_cast<std::streamsize>(truth_buf.size()));
      truth_buf.clear();
    }
    if (imu.is_open() && (force || imu_buf.size() > (1u << 20))) {
      imu.write(imu_buf.data(), static_cast<std::streamsize>(imu_buf.size()));
      imu_buf.clear();
    }
  };
  auto on_truth = [&](const core::TruthEpoch& e) {
    drivers::formats::append_nav_csv_row(truth_buf, core::to_nav_epoch(e));
    last = e;
    ++epochs;
    if ((epochs & 1023) == 0) progress.update(epochs);
    flush(false);
  };
  try {
    if (imu.is_open()) {
      core::synthesize_imu(scenario, rate_hz, model, seed.value_or(1),
                           [&](const core::TruthEpoch& e, const core::ImuIncrement* inc) {
                             on_truth(e);
                             if (inc) {
                               drivers::formats::append_imu_csv_row(imu_buf, core::to_imu_sample(*inc));
                               ++imu_rows;
                             }
                           });
    } else {
      core::generate_truth(scenario, rate_hz, [&](const core::TruthEpoch& e) { on_truth(e); });
    }
  } catch (const std::exception& e) {
    // No partial truth is left behind to be mistaken for a whole one.
    truth.close();
    std::error_code ec;
    std::filesystem::remove(f["--out"], ec);
    if (imu.is_open()) {
      imu.close();
      std::filesystem::remove(f["--imu"], ec);
    }
    // Path-dependent refusals (leaving the height range, reaching a pole).
    if (dynamic_cast<const std::invalid_argument*>(&e)) throw InputError(scen_path + ": " + e.what());
    throw;
  }
  flush(true);
  progress.finish();
  truth.close();
  if (!truth) throw InputError("error while writing " + f["--out"]);
  if (imu.is_open()) {
    imu.close();
    if (!imu) throw InputError("error while writing " + f["--imu"]);
  }

  const double duration_s = core::scenario_duration_s(scenario);
  if (f.count("--json")) {
    nlohmann::json j = {{"truth", f["--out"]},
                        {"epochs", epochs},
                        {"rate_hz", rate_hz},
                        {"duration_s", duration_s},
                        {"segments", scenario.segments.size()},
                        {"final",
                         {{"lat_deg", core::rad_to_deg(last.lat_rad)},
                          {"lon_deg", core::rad_to_deg(last.lon_rad)},
                          {"height_m", last.height_m},
                          {"ve_mps", last.v_enu_mps.x()},
                          {"vn_mps", last.v_enu_mps.y()},
                          {"vu_mps", last.v_enu_mps.z()},
                          {"heading_deg", core::rad_to_deg(last.heading_rad)},
                          {"pitch_deg", core::rad_to_deg(last.pitch_rad)},
                          {"roll_deg", core::rad_to_deg(last.roll_rad)}}}};
    if (imu.is_open()) j["imu"] = {{"file", f["--imu"]}, {"samples", imu_rows}, {"seed", seed.value_or(1)}};
    std::cout << j.dump(2) << std::endl;
  } else {
    Table t(std::vector<std::string>{});
    t.row({"truth", f["--out"] + " (" + std::to_string(epochs) + " epochs at " + plain(rate_hz) + " Hz)"});
    t.row({"duration", plain(duration_s) + " s, " + std::to_string(scenario.segments.size()) + " segments"});
    if (imu.is_open())
      t.row({"IMU", f["--imu"] + " (" + std::to_string(imu_rows) + " samples, seed " + std::to_string(seed.value_or(1)) + ")"});
    auto fx = [](double v, int decimals) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
      return std::string(buf);
    };
    t.row({"final position", fx(core::rad_to_deg(last.lat_rad), 9) + "°, " + fx(core::rad_to_deg(last.lon_rad), 9) + "°, " +
                                 fx(last.height_m, 3) + " m"});
    t.row({"final velocity E/N/U", fx(last.v_enu_mps.x(), 3) + ", " + fx(last.v_enu_mps.y(), 3) + ", " +
                                       fx(last.v_enu_mps.z(), 3) + " m/s"});
    t.row({"final heading/pitch/roll", fx(core::rad_to_deg(last.heading_rad), 6) + "°, " +
                                           fx(core::rad_to_deg(last.pitch_rad), 6) + "°, " +
                                           fx(core::rad_to_deg(last.roll_rad), 6) + "°"});
    std::cout << t.str();
  }
  return 0;
}

}  // namespace navcal::cli
