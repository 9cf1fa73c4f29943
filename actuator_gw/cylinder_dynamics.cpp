#include "actuator_gw/cylinder_dynamics.hpp"

#include <algorithm>
#include <cmath>

namespace hil::can {

std::string CylinderDynamicsParams::validate() const {
  if (!(time_constant_s >= 0.0) || !std::isfinite(time_constant_s))
    return "time_constant_s must be >= 0 (got " + std::to_string(time_constant_s) + ")";
  if (!(rate_limit_N_per_s > 0.0)) return "rate_limit_N_per_s must be > 0 (got " + std::to_string(rate_limit_N_per_s) + ")";
  if (!(force_max_N > 0.0) || !std::isfinite(force_max_N))
    return "force_max_N must be > 0 (got " + std::to_string(force_max_N) + ")";
  return {};
}

CylinderStep step_cylinder_force(const CylinderDynamicsParams& p, double force_N, double target_N, double dt_s) {
  CylinderStep out;
  double target = target_N;
  if (target > p.force_max_N) { target = p.force_max_N; out.limited = true; }
  if (target < -p.force_max_N) { target = -p.force_max_N; out.limited = true; }
  const double alpha = p.time_constant_s > 0.0 ? 1.0 - std::exp(-dt_s / p.time_constant_s) : 1.0;
  double delta = (target - force_N) * alpha;
  const double max_delta = p.rate_limit_N_per_s * dt_s;
  if (std::abs(delta) > max_delta) {
    delta = std::copysign(max_delta, delta);
    out.limited = true;
  }
  out.force_N = std::clamp(force_N + delta, -p.force_max_N, p.force_max_N);
  return out;
}

}  // namespace hil::can
