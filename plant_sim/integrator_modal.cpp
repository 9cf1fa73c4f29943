// Method::kModalExact of PlantIntegrator (plant_sim/integrator.hpp): no SUNDIALS. Every mode is propagated by
// the exact exponential of its 3x3 augmented matrix [[-c, -w^2, g], [1, 0, 0], [0, 0, 0]] (g = the mode's force,
// held over the step; external loads at the middle of the interval); the energy account closes by construction.
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

#include <unsupported/Eigen/MatrixFunctions>

#include "plant_sim/integrator_method.hpp"

namespace hil::plant::detail {
namespace {

class ModalExactMethod final : public IntegrationMethod {
 public:
  explicit ModalExactMethod(PlantCore& core) : core_(core) {}

  void reset() override { steps_ = 0; }

  void advance_to(double t_s) override {
    const int n_dof = core_.n_dof;
    const double h = t_s - core_.t_s;
    const int64_t key = static_cast<int64_t>(std::llround(h * 1e9));
    const std::vector<Eigen::Matrix3d>* E = nullptr;
    for (const auto& [k, mats] : cache_)
      if (k == key) E = &mats;
    if (!E) {
      constexpr size_t kCacheSize = 4;  // the loop uses one or two step lengths
      if (cache_.size() >= kCacheSize) cache_.erase(cache_.begin());
      std::vector<Eigen::Matrix3d> mats(n_dof);
      for (int i = 0; i < n_dof; ++i) {
        Eigen::Matrix3d a;
        a << -core_.c[i], -core_.w2[i], 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0;
        mats[i] = (a * h).exp();
      }
      cache_.emplace_back(key, std::move(mats));
      E = &cache_.back().second;
    }
    // Modal forces over the step: actuators (fu) plus external loads at the middle of the interval.
    if (core_.needs_restart) {
      core_.fu = core_.Gu * core_.u;
      core_.needs_restart = false;
    }
    Eigen::VectorXd ge = Eigen::VectorXd::Zero(n_dof);
    if (core_.n_signals > 0) {
      core_.load_forcing(core_.t_s + 0.5 * h);
      ge = core_.work;
    }
    Eigen::VectorXd& z = core_.z;
    const Eigen::VectorXd& fu = core_.fu;
    double supplied = 0.0, external = 0.0, dissipated = 0.0;
    for (int i = 0; i < n_dof; ++i) {
      const double v = z[2 * i], eta = z[2 * i + 1];
      const double g = fu[i] + ge[i];
      const Eigen::Matrix3d& e = (*E)[i];
      const double v1 = e(0, 0) * v + e(0, 1) * eta + e(0, 2) * g;
      const double eta1 = e(1, 0) * v + e(1, 1) * eta + e(1, 2) * g;
      const double d_eta = eta1 - eta;
      const double d_h = 0.5 * ((v1 * v1 - v * v) + core_.w2[i] * (eta1 * eta1 - eta * eta));
      supplied += fu[i] * d_eta;
      external += ge[i] * d_eta;
      dissipated += g * d_eta - d_h;
      z[2 * i] = v1;
      z[2 * i + 1] = eta1;
    }
    core_.quad[0] += supplied;
    core_.quad[1] += dissipated;
    core_.quad[2] += external;
    ++steps_;
    core_.t_s = t_s;
  }

  IntegratorStats stats() const override {
    IntegratorStats s;
    s.steps = steps_;
    return s;
  }

 private:
  PlantCore& core_;
  // Per-mode 3x3 propagators for the last step lengths used (key: step in ns).
  std::vector<std::pair<int64_t, std::vector<Eigen::Matrix3d>>> cache_;
  long steps_ = 0;
};

}  // namespace

std::unique_ptr<IntegrationMethod> make_modal_exact_method(PlantCore& core, const IntegratorOptions&) {
  if (core.coordinates != Coordinates::kModal)
    throw std::invalid_argument("PlantIntegrator: the modal-exact method needs a classically damped model in modal "
                                "coordinates ('" + core.model.name + "' is not, or kPhysical was asked for); use kCvodes");
  return std::make_unique<ModalExactMethod>(core);
}

}  // namespace hil::plant::detail
