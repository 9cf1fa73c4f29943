#include "plant_sim/force_input.hpp"

#include <cmath>
#include <sstream>

namespace hil::plant {

std::optional<std::string> check_forces(const std::vector<double>& force_N, const Eigen::VectorXd& u_max_N,
                                        double limit_tolerance) {
  std::ostringstream os;
  if (static_cast<int>(force_N.size()) != u_max_N.size()) {
    os << "force vector has " << force_N.size() << " entries, the model has " << u_max_N.size() << " actuators";
    return os.str();
  }
  for (size_t i = 0; i < force_N.size(); ++i) {
    const double f = force_N[i];
    if (!std::isfinite(f)) {
      os << "force[" << i << "] is not finite (" << f << ")";
      return os.str();
    }
    const double limit = u_max_N[static_cast<int>(i)] * (1.0 + limit_tolerance);
    if (std::abs(f) > limit) {
      os << "force[" << i << "] = " << f << " N exceeds the actuator limit " << u_max_N[static_cast<int>(i)]
         << " N";
      return os.str();
    }
  }
  return std::nullopt;
}

}  // namespace hil::plant
