#include "navcal/drivers/modbus_environment_sensor.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <mutex>

#include "navcal/drivers/device_error.hpp"

namespace navcal::drivers {

struct ModbusEnvironmentSensor::Impl {
  ModbusEnvironmentSensorConfig cfg;
  std::mutex m;
  modbus_t* ctx = nullptr;

  std::string name() const { return "environment " + cfg.host + ":" + std::to_string(cfg.port); }

  void close() {
    if (!ctx) return;
    modbus_close(ctx);
    modbus_free(ctx);
    ctx = nullptr;
  }

  void connect() {
    modbus_t* c = modbus_new_tcp(cfg.host.c_str(), cfg.port);
    if (!c) throw DeviceError(name(), std::string("cannot create a Modbus context (") + modbus_strerror(errno) + ")");
    modbus_set_slave(c, cfg.unit_id);
    const int ms = cfg.response_timeout_ms;
    modbus_set_response_timeout(c, static_cast<std::uint32_t>(ms / 1000), static_cast<std::uint32_t>(ms % 1000) * 1000);
    if (modbus_connect(c) != 0) {
      const std::string err = modbus_strerror(errno);
      modbus_free(c);
      throw DeviceError(name(), "cannot connect (" + err + ")");
    }
    ctx = c;
  }

  std::uint16_t read_register(int address, const char* what) {
    if (!ctx) connect();
    std::uint16_t v = 0;
    const int rc = cfg.input_registers ? modbus_read_input_registers(ctx, address, 1, &v)
                                       : modbus_read_registers(ctx, address, 1, &v);
    if (rc != 1) {
      const std::string err = rc < 0 ? modbus_strerror(errno) : "a short reply";
      modbus_flush(ctx);
      close();  // reconnect on the next read
      throw DeviceError(name(), std::string("reading the ") + what + " (" + (cfg.input_registers ? "input" : "holding") +
                                    " register " + std::to_string(address) + ") failed: " + err);
    }
    return v;
  }
};

ModbusEnvironmentSensor::ModbusEnvironmentSensor(ModbusEnvironmentSensorConfig cfg) : impl_(std::make_unique<Impl>()) {
  impl_->cfg = std::move(cfg);
  impl_->connect();
}

ModbusEnvironmentSensor::~ModbusEnvironmentSensor() { impl_->close(); }

EnvironmentReading ModbusEnvironmentSensor::read() {
  std::lock_guard lk(impl_->m);
  const auto t = static_cast<std::int16_t>(impl_->read_register(impl_->cfg.temperature_register, "temperature"));
  const std::uint16_t h = impl_->read_register(impl_->cfg.humidity_register, "humidity");
  EnvironmentReading r{t * impl_->cfg.temperature_scale_c, h * impl_->cfg.humidity_scale_pct};
  if (!(r.temperature_c >= -40 && r.temperature_c <= 85) || !(r.humidity_pct >= 0 && r.humidity_pct <= 100)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "implausible reading %.1f °C, %.1f %% RH (raw %d, %u): check the register map and scales",
                  r.temperature_c, r.humidity_pct, static_cast<int>(t), static_cast<unsigned>(h));
    throw DeviceError(impl_->name(), buf);
  }
  return r;
}

std::string ModbusEnvironmentSensor::name() const { return impl_->name(); }

}  // namespace navcal::drivers
