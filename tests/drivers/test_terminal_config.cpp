#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "navcal/core/units.hpp"
#include "navcal/drivers/emulators/virtual_terminal.hpp"

using namespace navcal;
using navcal::drivers::emulators::virtual_terminal_config_from_json;
using navcal::drivers::emulators::VirtualTerminalConfig;

namespace {

const char* const kFull = R"({
  "seed": 42,
  "gyro": {
    "scale_factor_ppm": [100, -50, 25.5],
    "bias_dph": [0.5, -0.3, 1.2],
    "misalignment_arcsec": {"yx": 10, "zx": -20, "xy": 30, "zy": -40, "xz": 50, "yz": -60},
    "arw_dpsh": 0.01
  },
  "accel": {"bias_mg": [1, -2, 0.5]},
  "output_rate_hz": 200,
  "latitude_deg": 39.98,
  "height_m": 55
})";

// Expects the config to be rejected with a message naming `path`.
void expect_rejected(const std::string& json, const std::string& path) {
  try {
    virtual_terminal_config_from_json(json);
    ADD_FAILURE() << "accepted: " << json;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << "message \"" << e.what() << "\" does not name " << path;
  }
}

}  // namespace

TEST(VirtualTerminalConfigJson, FullExampleConvertsToSi) {
  const VirtualTerminalConfig c = virtual_terminal_config_from_json(kFull);
  EXPECT_EQ(c.seed, 42u);
  EXPECT_DOUBLE_EQ(c.imu.gyro.scale_factor_error.x(), 100e-6);
  EXPECT_DOUBLE_EQ(c.imu.gyro.scale_factor_error.y(), -50e-6);
  EXPECT_DOUBLE_EQ(c.imu.gyro.scale_factor_error.z(), 25.5e-6);
  // 1 °/h = π/180/3600 rad/s
  EXPECT_NEAR(c.imu.gyro.bias_radps.x(), 0.5 * 4.84813681109536e-6, 1e-18);
  EXPECT_NEAR(c.imu.gyro.bias_radps.y(), -0.3 * 4.84813681109536e-6, 1e-18);
  EXPECT_NEAR(c.imu.gyro.bias_radps.z(), 1.2 * 4.84813681109536e-6, 1e-18);
  // L_ij at row i, column j; 1″ = 4.8481368e-6 rad.
  const double as = 4.84813681109536e-6;
  const auto& L = c.imu.gyro.misalignment_rad;
  EXPECT_NEAR(L(1, 0), 10 * as, 1e-15);
  EXPECT_NEAR(L(2, 0), -20 * as, 1e-15);
  EXPECT_NEAR(L(0, 1), 30 * as, 1e-15);
  EXPECT_NEAR(L(2, 1), -40 * as, 1e-15);
  EXPECT_NEAR(L(0, 2), 50 * as, 1e-15);
  EXPECT_NEAR(L(1, 2), -60 * as, 1e-15);
  EXPECT_EQ(L.diagonal().squaredNorm(), 0.0);
  // 1 °/√h = (π/180)/60 rad/√s
  EXPECT_NEAR(c.imu.gyro.arw_radpsqrts, 0.01 * (core::kPi / 180.0) / 60.0, 1e-18);
  EXPECT_NEAR(c.imu.accel.bias_mps2.x(), 1e-3 * 9.80665, 1e-15);
  EXPECT_NEAR(c.imu.accel.bias_mps2.y(), -2e-3 * 9.80665, 1e-15);
  EXPECT_NEAR(c.imu.accel.bias_mps2.z(), 0.5e-3 * 9.80665, 1e-15);
  EXPECT_DOUBLE_EQ(c.output_rate_hz, 200.0);
  EXPECT_NEAR(c.latitude_rad, 39.98 * core::kPi / 180.0, 1e-15);
  EXPECT_DOUBLE_EQ(c.height_m, 55.0);
}

TEST(VirtualTerminalConfigJson, AbsentFieldsKeepTheBase) {
  VirtualTerminalConfig base;
  base.port = 4321;
  base.output_rate_hz = 50;
  base.imu.gyro.bias_radps = {1e-6, 2e-6, 3e-6};
  base.imu.gyro.misalignment_rad(0, 1) = 1e-4;
  const auto c = virtual_terminal_config_from_json(R"({"gyro": {"misalignment_arcsec": {"yx": 3}}})", base);
  EXPECT_EQ(c.port, 4321);
  EXPECT_DOUBLE_EQ(c.output_rate_hz, 50.0);
  EXPECT_EQ(c.imu.gyro.bias_radps, base.imu.gyro.bias_radps);
  EXPECT_DOUBLE_EQ(c.imu.gyro.misalignment_rad(0, 1), 1e-4);
  EXPECT_NEAR(c.imu.gyro.misalignment_rad(1, 0), 3 * 4.84813681109536e-6, 1e-15);
  EXPECT_EQ(virtual_terminal_config_from_json("{}").seed, VirtualTerminalConfig{}.seed);
}

TEST(VirtualTerminalConfigJson, BadInputNamesTheField) {
  expect_rejected(R"({"gyro": {"bias_dph": [0.1, "x", 0.3]}})", "gyro.bias_dph[1] must be a number");
  expect_rejected(R"({"gyro": {"bias_dph": [0.1, 0.2]}})", "gyro.bias_dph must be an array of 3");
  expect_rejected(R"({"gyro": {"bias_dph": 0.1}})", "gyro.bias_dph must be an array of 3");
  expect_rejected(R"({"gyro": {"scale_factor_ppm": [1, 2, 3, 4]}})", "gyro.scale_factor_ppm");
  expect_rejected(R"({"gyro": {"scale_factor_ppm": [1, 2e5, 3]}})", "gyro.scale_factor_ppm[1]");
  // A literal beyond a double fails while parsing, before any field is known: the message quotes it.
  expect_rejected(R"({"gyro": {"scale_factor_ppm": [1, 1e999, 3]}})", "number overflow parsing '1e999'");
  expect_rejected(R"({"gyro": {"bias_dph": [null, 0, 0]}})", "gyro.bias_dph[0] must be a number");
  expect_rejected(R"({"gyro": {"bias_dph": [true, 0, 0]}})", "gyro.bias_dph[0] must be a number");
  expect_rejected(R"({"gyro": {"misalignment_arcsec": {"xx": 1}}})", "gyro.misalignment_arcsec.xx is not a known field");
  expect_rejected(R"({"gyro": {"misalignment_arcsec": {"yx": "1"}}})", "gyro.misalignment_arcsec.yx must be a number");
  expect_rejected(R"({"gyro": {"misalignment_arcsec": {"yx": 1e6}}})", "gyro.misalignment_arcsec.yx");
  expect_rejected(R"({"gyro": {"misalignment_arcsec": [1, 2, 3, 4, 5, 6]}})", "gyro.misalignment_arcsec must be an object");
  expect_rejected(R"({"gyro": {"arw_dpsh": -0.1}})", "gyro.arw_dpsh");
  expect_rejected(R"({"gyro": {"bias_dps": [0, 0, 0]}})", "gyro.bias_dps is not a known field");
  expect_rejected(R"({"gyro": [1, 2, 3]})", "gyro must be an object");
  expect_rejected(R"({"seeds": 1})", "seeds is not a known field");
  expect_rejected(R"({"seed": -1})", "seed must be a non-negative integer");
  expect_rejected(R"({"seed": 1.5})", "seed must be a non-negative integer");
  expect_rejected(R"({"output_rate_hz": 5000})", "output_rate_hz must be within 1");
  expect_rejected(R"({"output_rate_hz": 0.5})", "output_rate_hz must be within 1");
  expect_rejected(R"({"latitude_deg": 91})", "latitude_deg");
  expect_rejected(R"({"height_m": "high"})", "height_m must be a number");
  expect_rejected(R"({"accel": {"bias_mg": [0, 0, 5000]}})", "accel.bias_mg[2]");
  expect_rejected(R"({"accel": {"scale_ppm": [0, 0, 0]}})", "accel.scale_ppm is not a known field");
  expect_rejected(R"({"gyro": {)", "not valid JSON");
  expect_rejected(R"([1, 2])", "must be a JSON object");
}

// The whole E.json error model (formats::imu_error_model_from_json) and the
// navigation settings; absent terms keep the base.
TEST(VirtualTerminalConfigJson, FullImuModelAndNavigationFields) {
  const auto c = virtual_terminal_config_from_json(R"({
    "gyro": {"bias_instability_dph": 0.2, "bias_instability_tau_s": 300, "rrw_dphsh": 0.5, "bias_white_dph": 0.01},
    "accel": {"scale_factor_ppm": [100, 200, -300], "misalignment_arcsec": {"xy": 60}, "vrw_mpsh": 0.03,
              "bias_instability_mg": 0.02, "bias_instability_tau_s": 500, "random_walk_mpssh": 0.001},
    "output_format": "INSPVAXA", "output_rate_hz": 50, "imu_source": "EXTERNAL", "sdk_port": 4555,
    "longitude_deg": 116.3, "internal_imu_rate_hz": 400, "lever_arm_m": [0.5, -0.2, 1.0], "gyrocompass_s": 90,
    "height_hold_sigma_m": 0, "filter_imu": {"gyro": {"arw_dpsh": 0.3}, "accel": {"vrw_mpsh": 0.1}}
  })");
  EXPECT_NEAR(c.imu.gyro_noise.bias_instability_sigma, core::dph_to_radps(0.2), 1e-15);
  EXPECT_DOUBLE_EQ(c.imu.gyro_noise.bias_instability_tau_s, 300.0);
  EXPECT_NEAR(c.imu.gyro_noise.random_walk, core::dph_to_radps(0.5) / 60.0, 1e-15);
  EXPECT_NEAR(c.imu.gyro_noise.bias_white_sigma, core::dph_to_radps(0.01), 1e-15);
  EXPECT_DOUBLE_EQ(c.imu.accel.scale_factor_error.z(), -300e-6);
  EXPECT_NEAR(c.imu.accel.misalignment_rad(0, 1), core::arcsec_to_rad(60.0), 1e-15);
  EXPECT_NEAR(c.imu.accel.vrw_mpspsqrts, 0.03 / 60.0, 1e-15);
  EXPECT_NEAR(c.imu.accel_noise.bias_instability_sigma, 0.02e-3 * 9.80665, 1e-15);
  EXPECT_NEAR(c.imu.accel_noise.random_walk, 0.001 / 60.0, 1e-15);
  EXPECT_EQ(c.output_format, drivers::emulators::TerminalOutputFormat::Inspvaxa);
  EXPECT_DOUBLE_EQ(c.output_rate_hz, 50.0);
  EXPECT_EQ(c.imu_source, drivers::emulators::TerminalImuSource::External);
  EXPECT_EQ(c.sdk_port, 4555);
  EXPECT_NEAR(c.longitude_rad, core::deg_to_rad(116.3), 1e-15);
  EXPECT_DOUBLE_EQ(c.internal_imu_rate_hz, 400.0);
  EXPECT_EQ(c.nav.lever_arm_b_m, Eigen::Vector3d(0.5, -0.2, 1.0));
  EXPECT_DOUBLE_EQ(c.nav.gyrocompass_s, 90.0);
  EXPECT_EQ(c.nav.height_hold_sigma_m, 0.0) << "0 turns the outage height hold off";
  EXPECT_NEAR(c.nav.filter_imu.gyro.arw_radpsqrts, core::dpsh_to_radpssqrt(0.3), 1e-15);
  EXPECT_NEAR(c.nav.filter_imu.accel.vrw_mpspsqrts, 0.1 / 60.0, 1e-15);
  EXPECT_EQ(c.nav.filter_imu.gyro.bias_radps, Eigen::Vector3d::Zero()) << "filter_imu is a whole model";
  // Own-IMU terms not named keep the base (the defaults here).
  EXPECT_EQ(c.imu.gyro.bias_radps, Eigen::Vector3d::Zero());

  expect_rejected(R"({"output_format": "NMEA"})", "output_format must be one of GTIMU, GPFPD, INSPVAXA");
  expect_rejected(R"({"output_format": "GPFPD", "output_rate_hz": 500})", "output_rate_hz must be within 1…200");
  expect_rejected(R"({"imu_source": "BOTH"})", "imu_source must be INTERNAL or EXTERNAL");
  expect_rejected(R"({"sdk_port": 70000})", "sdk_port");
  expect_rejected(R"({"gyro": {"bias_instability_dph": 0.1}})", "bias_instability_tau_s");
  expect_rejected(R"({"accel": {"vrw_mpsh": -1}})", "accel.vrw_mpsh must be ≥ 0");
  expect_rejected(R"({"filter_imu": {"gyro": {"arw": 1}}})", "filter_imu.gyro.arw is not a known field");
  expect_rejected(R"({"filter_imu": {"imu": {}}})", "filter_imu.imu is not a known field");
  expect_rejected(R"({"lever_arm_m": [0, 0, 500]})", "lever_arm_m[2]");
  expect_rejected(R"({"gyrocompass_s": 0.1})", "gyrocompass_s must be within");
  expect_rejected(R"({"height_hold_sigma_m": -1})", "height_hold_sigma_m must be within 0…10000 m (0 = off)");
  expect_rejected(R"({"height_hold_sigma_m": "5"})", "height_hold_sigma_m");
}
