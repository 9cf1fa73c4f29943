#pragma once
// IdealCylinders: actuator_gw --cylinders ideal (docs/actuator_gw.md), no CAN at all: every valid command is
// the state the cylinders reach at once, each force clamped to its cylinder's floor(force_max_N); the state
// carries the command's stamp and seq, stroke 0 and status ACTIVE. A command of the wrong length or with a
// non-finite force is rejected: no state is published for it, so the plant keeps the forces of the last
// state. Pure; tested in tests/actuator_gw/can_process_test.cpp.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/can_config.hpp"
#include "actuator_gw/gateway.hpp"

namespace hil::can {

class IdealCylinders final {
 public:
  explicit IdealCylinders(const CanConfig& config);

  std::size_t size() const { return limit_N_.size(); }
  // The state for `command`; nothing when it is rejected, with the reason in `why` (if given).
  std::optional<StateSample> apply(const CommandSample& command, std::string* why = nullptr);

 private:
  std::vector<double> limit_N_;
  std::vector<double> force_N_;
};

}  // namespace hil::can
