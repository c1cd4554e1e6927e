#pragma once
// Shared helpers of the CALTT-3 tests: a fast virtual clock, a polling wait,
// and a raw libmodbus client that speaks the map directly (the "outside tool").
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include "navcal/drivers/caltt3.hpp"
#include "navcal/drivers/emulators/turntable_emulator.hpp"
#include "navcal/drivers/emulators/virtual_clock.hpp"

namespace navcal::test {

namespace c3 = drivers::caltt3;

/// Simulated time runs `speed`× faster than the wall clock.
inline std::shared_ptr<drivers::emulators::VirtualClock> fast_clock(double speed = 20.0) {
  return std::make_shared<drivers::emulators::VirtualClock>(speed, core::GpsTimeNs{1'400'000'000'000'000'000});
}

/// Poll `pred` until it holds or `timeout` of wall time passes.
template <class P>
bool wait_for(P pred, std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

/// A bare libmodbus client on the CALTT-3 map (no driver logic, no heartbeat of its own).
class RawClient {
 public:
  explicit RawClient(int port, const char* host = "127.0.0.1") : ctx_(modbus_new_tcp(host, port)) {
    if (!ctx_) throw std::runtime_error("raw client: modbus_new_tcp failed");
    modbus_set_response_timeout(ctx_, 1, 0);
    if (modbus_connect(ctx_) != 0) {
      const std::string e = modbus_strerror(errno);
      modbus_free(ctx_);
      throw std::runtime_error("raw client: cannot connect to port " + std::to_string(port) + " (" + e + ")");
    }
  }
  ~RawClient() { close(); }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  void close() {
    if (ctx_) {
      modbus_close(ctx_);
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }

  std::uint16_t ir(int addr) {
    std::uint16_t v = 0;
    if (modbus_read_input_registers(ctx_, addr, 1, &v) != 1) throw std::runtime_error(std::string("raw client: read IR failed: ") + modbus_strerror(errno));
    return v;
  }
  float ir_f32(int addr) {
    std::uint16_t v[2];
    if (modbus_read_input_registers(ctx_, addr, 2, v) != 2) throw std::runtime_error(std::string("raw client: read IR failed: ") + modbus_strerror(errno));
    return c3::decode_f32(v, c3::WordOrder::ABCD);
  }
  std::uint16_t hr(int addr) {
    std::uint16_t v = 0;
    if (modbus_read_registers(ctx_, addr, 1, &v) != 1) throw std::runtime_error(std::string("raw client: read HR failed: ") + modbus_strerror(errno));
    return v;
  }
  float hr_f32(int addr) {
    std::uint16_t v[2];
    if (modbus_read_registers(ctx_, addr, 2, v) != 2) throw std::runtime_error(std::string("raw client: read HR failed: ") + modbus_strerror(errno));
    return c3::decode_f32(v, c3::WordOrder::ABCD);
  }
  void write(int addr, std::uint16_t v) {
    if (modbus_write_register(ctx_, addr, v) != 1) throw std::runtime_error(std::string("raw client: write failed: ") + modbus_strerror(errno));
  }
  void write_f32(int addr, float v) {
    std::uint16_t r[2];
    c3::encode_f32(v, c3::WordOrder::ABCD, r);
    if (modbus_write_registers(ctx_, addr, 2, r) != 2) throw std::runtime_error(std::string("raw client: write failed: ") + modbus_strerror(errno));
  }

  /// Bump CMD_SEQ after the command registers were written; return CMD_RESULT.
  std::uint16_t commit() {
    std::uint16_t seq = static_cast<std::uint16_t>(hr(c3::HR_CMD_SEQ) + 1);
    if (seq == 0) seq = 1;
    write(c3::HR_CMD_SEQ, seq);
    for (int i = 0; i < 500; ++i) {
      if (ir(c3::IR_CMD_ACK_SEQ) == seq) return ir(c3::IR_CMD_RESULT);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    throw std::runtime_error("raw client: command not acknowledged");
  }
  std::uint16_t global(std::uint16_t cmd) {
    write(c3::HR_GLOBAL_CMD, cmd);
    return commit();
  }
  std::uint16_t axis(int n, std::uint16_t cmd) {
    write(c3::axis_base(n) + c3::HR_AXIS_CMD, cmd);
    return commit();
  }
  /// Rate mode on axis n (1 inner … 3 outer) at `rate_dps`.
  std::uint16_t go_rate(int n, float rate_dps) {
    write_f32(c3::axis_base(n) + c3::HR_RATE_SETPOINT, rate_dps);
    write(c3::axis_base(n) + c3::HR_MODE_REQ, static_cast<std::uint16_t>(drivers::AxisMode::Rate));
    return axis(n, c3::Go);
  }
  /// Interlock closed and axis n enabled, as an outside tool would do it.
  void prepare(int n) {
    ASSERT_EQ(global(c3::ResetFaults), c3::Ok);
    ASSERT_EQ(global(c3::InterlockClose), c3::Ok);
    ASSERT_EQ(axis(n, c3::Enable), c3::Ok);
  }
  void heartbeat() { write(c3::HR_HEARTBEAT_IN, ++hb_); }

  modbus_t* ctx() { return ctx_; }

 private:
  modbus_t* ctx_ = nullptr;
  std::uint16_t hb_ = 0;
};

}  // namespace navcal::test
