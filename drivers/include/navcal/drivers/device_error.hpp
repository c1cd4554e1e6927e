#pragma once
#include <stdexcept>
#include <string>

namespace navcal::drivers {

/// A device failed or refused: the message names the device and what happened,
/// in words an operator can act on ("turntable 127.0.0.1:1502: link lost after
/// 3 failed polls (Connection timed out)").
class DeviceError : public std::runtime_error {
 public:
  DeviceError(std::string device, const std::string& what)
      : std::runtime_error(device + ": " + what), device_(std::move(device)) {}
  const std::string& device() const { return device_; }

 private:
  std::string device_;
};

}  // namespace navcal::drivers
