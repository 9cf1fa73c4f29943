#include "plant_sim/force_input.hpp"

#include <span>

#include "idl/sample_checks.hpp"

namespace hil::plant {

std::optional<std::string> check_forces(const std::vector<double>& force_N, const Eigen::VectorXd& u_max_N,
                                        double limit_tolerance) {
  return hil::dds::check_force_vector(force_N, std::span<const double>(u_max_N.data(), static_cast<size_t>(u_max_N.size())),
                                      limit_tolerance);
}

}  // namespace hil::plant
