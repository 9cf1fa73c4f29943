#pragma once
// Force dynamics of a simulated hydraulic cylinder: first-order tracking with a rate limit and saturation.
//
// Over one step of length dt the force f moves towards the target r (already saturated to +-force_max_N) as
// the exact solution of tau * df/dt = r - f, i.e. f + (r - f) * (1 - exp(-dt / tau)); the change is then
// limited to +-rate_limit_N_per_s * dt and the result to +-force_max_N. `limited` reports whether the
// saturation or the rate limit was active. tau_s = 0 means the force reaches the target in one step (still
// rate-limited). Pure and deterministic: the same inputs give the same outputs.
#include <string>

namespace hil::can {

struct CylinderDynamicsParams {
  // Defaults for a servo-hydraulic force loop of roughly 30 Hz bandwidth and a 100 kN cylinder
  // (the paper's u_max); the building file or the cylinder file overrides them per cylinder.
  static constexpr double kDefaultTimeConstant_s = 0.005;
  static constexpr double kDefaultRateLimit_N_per_s = 2.0e7;
  static constexpr double kDefaultForceMax_N = 100000.0;

  double time_constant_s = kDefaultTimeConstant_s;
  double rate_limit_N_per_s = kDefaultRateLimit_N_per_s;
  double force_max_N = kDefaultForceMax_N;

  // Empty when valid, else what is wrong (negative time constant, non-positive limits).
  std::string validate() const;
};

struct CylinderStep {
  double force_N = 0.0;
  bool limited = false;
};

CylinderStep step_cylinder_force(const CylinderDynamicsParams& params, double force_N, double target_N, double dt_s);

}  // namespace hil::can
