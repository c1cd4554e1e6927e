#pragma once
// How the terminal sits on the table's inner plate. Re-mounting is done by the
// operator at a real station (a prompt) and by the virtual station itself.
#include "navcal/core/orientation.hpp"

namespace navcal::drivers {

class Fixture {
 public:
  virtual ~Fixture() = default;
  /// Mount the terminal with the given body axis up along the inner axis.
  /// Returns once the terminal is mounted (a real one waits for the operator).
  virtual void mount(core::AxisUp orientation) = 0;
  virtual core::AxisUp mounted() const = 0;
};

}  // namespace navcal::drivers
