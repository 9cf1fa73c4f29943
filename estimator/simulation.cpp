#include "estimator/simulation.hpp"

#include <cmath>
#include <random>
#include <stdexcept>

namespace hil::estimator {

SimulatedRun simulate_sensors(const model::PhModel& full, const Eigen::VectorXd& x0, const SimulationOptions& o) {
  if (full.n_sensors() == 0) throw std::invalid_argument("simulate_sensors: the model has no sensors");
  if (x0.size() != full.n_state())
    throw std::invalid_argument("simulate_sensors: x0 has " + std::to_string(x0.size()) + " entries, the model " +
                                std::to_string(full.n_state()));
  if (!(o.sample_period_s > 0.0)) throw std::invalid_argument("simulate_sensors: sample_period_s must be positive");
  const auto d = model::discretise_midpoint(full, o.sample_period_s);
  const int steps = static_cast<int>(std::floor(o.duration_s / o.sample_period_s + 1e-9));
  const int hold = std::max(1, static_cast<int>(std::lround(o.input_hold_s / o.sample_period_s)));
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);

  // The external load through the midpoint rule: x_{k+1} += (I - h/2 A)^-1 h [f; 0].
  Eigen::PartialPivLU<Eigen::MatrixXd> implicit;
  if (o.external_force_N)
    implicit.compute(Eigen::MatrixXd::Identity(full.n_state(), full.n_state()) - 0.5 * o.sample_period_s * full.A());
  SimulatedRun run;
  Eigen::VectorXd x = x0;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(full.n_inputs());
  for (int k = 0; k <= steps; ++k) {
    if (k > 0) {
      if (o.input_force_N > 0.0 && (k - 1) % hold == 0)
        for (int a = 0; a < u.size(); ++a) u(a) = o.input_force_N * (2.0 * uniform(rng) - 1.0);
      x = d.step(x, u);
      if (o.external_force_N) {
        const Eigen::VectorXd f = o.external_force_N((k - 0.5) * o.sample_period_s);
        if (f.size() != full.n_dof())
          throw std::invalid_argument("simulate_sensors: external_force_N returned " + std::to_string(f.size()) +
                                      " entries, the model has " + std::to_string(full.n_dof()) + " DOFs");
        Eigen::VectorXd b = Eigen::VectorXd::Zero(full.n_state());
        b.head(full.n_dof()) = o.sample_period_s * f;
        x += implicit.solve(b);
      }
    }
    Frame f;
    f.y = full.C * x;
    f.u_N = u;
    for (int i = 0; i < full.n_sensors(); ++i) {
      const double sigma = full.sensors[static_cast<size_t>(i)].noise_std;
      const double noise = gauss(rng);
      const double draw = uniform(rng);
      const double sign = uniform(rng) < 0.5 ? -1.0 : 1.0;
      if (o.spike_fraction > 0.0 && draw < o.spike_fraction) {
        f.y(i) += sign * o.spike_sigma * sigma;
        ++run.spikes;
      } else {
        f.y(i) += sigma * noise;
      }
    }
    run.t_s.push_back(k * o.sample_period_s);
    run.x_true.push_back(x);
    run.frames.push_back(std::move(f));
  }
  return run;
}

}  // namespace hil::estimator
