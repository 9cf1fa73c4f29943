#include "actuator_gw/ideal_cylinders.hpp"

#include <algorithm>
#include <cmath>

#include "actuator_gw/can_codec.hpp"

namespace hil::can {

IdealCylinders::IdealCylinders(const CanConfig& config) : force_N_(config.cylinders.size(), 0.0) {
  for (const auto& c : config.cylinders) limit_N_.push_back(std::floor(c.dynamics.force_max_N));
}

std::optional<StateSample> IdealCylinders::apply(const CommandSample& command, std::string* why) {
  const auto& f = command.force_N;
  if (!command.rejected.empty()) {
    if (why) *why = "mpc/command seq " + std::to_string(command.seq) + " rejected: " + command.rejected;
    return std::nullopt;
  }
  if (f.size() != force_N_.size() || !std::all_of(f.begin(), f.end(), [](double x) { return std::isfinite(x); })) {
    if (why) *why = "mpc/command seq " + std::to_string(command.seq) + " rejected (length or non-finite force)";
    return std::nullopt;
  }
  for (std::size_t i = 0; i < force_N_.size(); ++i) force_N_[i] = std::clamp(f[i], -limit_N_[i], limit_N_[i]);
  StateSample s;
  s.stamp_ns = command.stamp_ns;
  s.seq = command.seq;
  s.force_N = force_N_;
  s.stroke_m.assign(force_N_.size(), 0.0);
  s.status.assign(force_N_.size(), static_cast<uint8_t>(DeviceState::kActive));
  return s;
}

}  // namespace hil::can
