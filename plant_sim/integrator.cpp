// PlantIntegrator (plant_sim/integrator.hpp): the facade, the plant's equations in the chosen coordinates
// (detail::PlantCore) and the factory of the integration methods (plant_sim/integrator_method.hpp).
#include "plant_sim/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "plant_sim/integrator_method.hpp"

namespace hil::plant {

const char* coordinates_name(Coordinates c) {
  switch (c) {
    case Coordinates::kAuto: return "auto";
    case Coordinates::kPhysical: return "physical";
    case Coordinates::kModal: return "modal";
  }
  return "?";
}

const char* method_name(Method m) {
  switch (m) {
    case Method::kCvodes: return "cvodes";
    case Method::kArkode: return "arkode";
    case Method::kModalExact: return "modal-exact";
  }
  return "?";
}

namespace detail {

std::unique_ptr<IntegrationMethod> make_integration_method(PlantCore& core, IntegratorOptions& options) {
  switch (options.method) {
    case Method::kCvodes: return make_cvodes_method(core, options);
    case Method::kArkode: return make_arkode_method(core, options);
    case Method::kModalExact: return make_modal_exact_method(core, options);
  }
  throw std::invalid_argument("PlantIntegrator: unknown integration method " +
                              std::to_string(static_cast<int>(options.method)));
}

void PlantCore::load_forcing(double t) const {
  int col = 0;
  for (const auto& load : loads) {
    load->signals(t, s.segment(col, load->n_signals()));
    col += load->n_signals();
  }
  work.noalias() = Ge * s;
}

void PlantCore::rhs(double t, const double* zz, double* zdot) const {
  // External load signals at t, projected (work = forcing on the modal velocities or on p).
  Eigen::Map<Eigen::VectorXd> zd(zdot, n);
  if (n_signals > 0) {
    load_forcing(t);
    work += fu;
  } else {
    work = fu;
  }
  if (coordinates == Coordinates::kModal) {
    for (int i = 0; i < n_dof; ++i) {
      const double v = zz[2 * i], eta = zz[2 * i + 1];
      zdot[2 * i] = -c[i] * v - w2[i] * eta + work[i];
      zdot[2 * i + 1] = v;
    }
  } else {
    Eigen::Map<const Eigen::VectorXd> p(zz, n_dof), q(zz + n_dof, n_dof);
    zd.head(n_dof).noalias() = -DMinv * p;
    zd.head(n_dof).noalias() -= K * q;
    zd.head(n_dof) += work;
    zd.tail(n_dof).noalias() = Minv * p;
  }
}

void PlantCore::quadrature_rhs(double t, const double* zz, double* qdot) const {
  if (coordinates == Coordinates::kModal) {
    double supplied = 0.0, dissipated = 0.0;
    for (int i = 0; i < n_dof; ++i) {
      const double v = zz[2 * i];
      supplied += fu[i] * v;
      dissipated += c[i] * v * v;
    }
    double external = 0.0;
    if (n_signals > 0) {
      load_forcing(t);
      for (int i = 0; i < n_dof; ++i) external += work[i] * zz[2 * i];
    }
    qdot[0] = supplied;
    qdot[1] = dissipated;
    qdot[2] = external;
  } else {
    Eigen::Map<const Eigen::VectorXd> p(zz, n_dof);
    const Eigen::VectorXd qdot_m_s = Minv * p;
    qdot[0] = fu.dot(qdot_m_s);
    qdot[1] = p.dot(Sdiss * p);
    double external = 0.0;
    if (n_signals > 0) {
      load_forcing(t);
      external = work.dot(qdot_m_s);
    }
    qdot[2] = external;
  }
}

}  // namespace detail

PlantIntegrator::PlantIntegrator(const model::PhModel& model, IntegratorOptions options,
                                 std::vector<std::shared_ptr<const ExternalLoad>> loads)
    : options_(options), core_(std::make_unique<detail::PlantCore>()) {
  detail::PlantCore& c = *core_;
  c.model = model;
  c.loads = std::move(loads);
  const model::PhModel& mdl = c.model;
  c.n = mdl.n_state();
  c.n_dof = mdl.n_dof();
  c.m = mdl.n_inputs();
  const int n = c.n, n_dof = c.n_dof;
  if (n != 2 * n_dof || mdl.K.rows() != n_dof || mdl.D.rows() != n_dof || mdl.Fu.rows() != n_dof)
    throw std::invalid_argument("PlantIntegrator: inconsistent model '" + mdl.name +
                                "': n_state must be 2 n_dof and M, D, K, Fu must have n_dof rows");
  if (!(options_.relative_tolerance > 0.0) || !(options_.absolute_tolerance_fraction > 0.0))
    throw std::invalid_argument("PlantIntegrator: tolerances must be positive");

  // External load patterns, stacked.
  c.n_signals = 0;
  for (const auto& load : c.loads) {
    if (!load || load->pattern().rows() != n_dof)
      throw std::invalid_argument("PlantIntegrator: an external load's pattern must have n_dof rows");
    c.n_signals += load->n_signals();
  }
  Eigen::MatrixXd P(n_dof, c.n_signals);
  {
    int col = 0;
    for (const auto& load : c.loads) {
      P.middleCols(col, load->n_signals()) = load->pattern();
      col += load->n_signals();
    }
  }

  // Try the modal coordinates.
  bool modal = false;
  Eigen::MatrixXd Phi;
  if (options_.coordinates != Coordinates::kPhysical) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(mdl.K, mdl.M);
    if (eig.info() == Eigen::Success) {
      Phi = eig.eigenvectors();  // Phi^T M Phi = I
      const Eigen::MatrixXd Cm = Phi.transpose() * mdl.D * Phi;
      bool classical = true;
      for (int j = 0; j < n_dof && classical; ++j)
        for (int i = 0; i < n_dof; ++i) {
          if (i == j) continue;
          const double bound =
              options_.modal_damping_tolerance * std::sqrt(std::abs(Cm(i, i) * Cm(j, j))) + 1e-300;
          if (std::abs(Cm(i, j)) > bound) { classical = false; break; }
        }
      if (classical) {
        modal = true;
        c.c = Cm.diagonal();
        c.w2 = eig.eigenvalues().cwiseMax(0.0);
      }
    }
    if (!modal && options_.coordinates == Coordinates::kModal)
      throw std::invalid_argument("PlantIntegrator: model '" + mdl.name +
                                  "' is not classically damped (Phi^T D Phi is not diagonal); use "
                                  "Coordinates::kPhysical or kAuto");
  }
  c.coordinates = modal ? Coordinates::kModal : Coordinates::kPhysical;

  if (modal) {
    c.T = Eigen::MatrixXd::Zero(n, n);
    c.T_inv = Eigen::MatrixXd::Zero(n, n);
    const Eigen::MatrixXd MPhi = mdl.M * Phi;
    for (int i = 0; i < n_dof; ++i) {
      c.T.col(2 * i).head(n_dof) = MPhi.col(i);
      c.T.col(2 * i + 1).tail(n_dof) = Phi.col(i);
      c.T_inv.row(2 * i).head(n_dof) = Phi.col(i).transpose();
      c.T_inv.row(2 * i + 1).tail(n_dof) = MPhi.col(i).transpose();
    }
    c.Gu = Phi.transpose() * mdl.Fu;
    c.Ge = Phi.transpose() * P;
    c.Phi = Phi;
    c.MPhi = MPhi;
    c.omega.resize(n_dof);
    for (int i = 0; i < n_dof; ++i) c.omega[i] = std::sqrt(c.w2[i]);
  } else {
    Eigen::LLT<Eigen::MatrixXd> llt(mdl.M);
    if (llt.info() != Eigen::Success)
      throw std::invalid_argument("PlantIntegrator: M of model '" + mdl.name + "' is not positive definite");
    c.Minv = llt.solve(Eigen::MatrixXd::Identity(n_dof, n_dof));
    c.DMinv = mdl.D * c.Minv;
    c.K = mdl.K;
    c.Sdiss = c.Minv * mdl.D * c.Minv;
    c.Gu = mdl.Fu;
    c.Ge = P;
  }

  c.u = Eigen::VectorXd::Zero(c.m);
  c.work = Eigen::VectorXd::Zero(n_dof);
  c.fu = Eigen::VectorXd::Zero(n_dof);
  c.s = Eigen::VectorXd::Zero(c.n_signals);
  c.abstol = Eigen::VectorXd::Zero(n);

  method_ = detail::make_integration_method(c, options_);
  reset(mdl.x0.size() == n ? mdl.x0 : Eigen::VectorXd::Zero(n), 0.0);
}

PlantIntegrator::~PlantIntegrator() = default;

void PlantIntegrator::reset(const Eigen::VectorXd& x0, double t0_s) {
  detail::PlantCore& c = *core_;
  const int n = c.n, n_dof = c.n_dof;
  if (x0.size() != n || !x0.allFinite())
    throw std::invalid_argument("PlantIntegrator::reset: x0 must be finite with n_state = " + std::to_string(n) +
                                " entries (got " + std::to_string(x0.size()) + ")");
  c.z = c.coordinates == Coordinates::kModal ? Eigen::VectorXd(c.T_inv * x0) : x0;
  c.t_s = t0_s;
  c.quad[0] = c.quad[1] = c.quad[2] = 0.0;
  c.u.setZero();
  c.h0_J = hamiltonian_J();

  // Energy-norm absolute tolerances.
  const double e_ref = std::max(c.h0_J, options_.energy_floor_J);
  const double a = options_.absolute_tolerance_fraction * std::sqrt(2.0 * e_ref);
  if (c.coordinates == Coordinates::kModal) {
    for (int i = 0; i < n_dof; ++i) {
      c.abstol[2 * i] = a;
      c.abstol[2 * i + 1] = a / std::max(c.omega[i], 1.0);
    }
  } else {
    for (int i = 0; i < n_dof; ++i) {
      c.abstol[i] = a * std::sqrt(c.model.M(i, i));
      c.abstol[n_dof + i] = a / std::sqrt(std::max(c.model.K(i, i), 1e-300));
    }
  }
  method_->reset();
  c.needs_restart = true;
}

void PlantIntegrator::set_forces(const Eigen::VectorXd& u_N) {
  detail::PlantCore& c = *core_;
  if (u_N.size() != c.m || !u_N.allFinite())
    throw std::invalid_argument("PlantIntegrator::set_forces: forces must be finite with n_inputs = " +
                                std::to_string(c.m) + " entries (got " + std::to_string(u_N.size()) + ")");
  if (u_N == c.u) return;  // unchanged: no discontinuity, keep the BDF history
  c.u = u_N;
  c.needs_restart = true;
}

void PlantIntegrator::hold_forces_until(double t_s) { core_->horizon_s = t_s; }

void PlantIntegrator::advance_to(double t_s) {
  if (!(t_s >= core_->t_s))
    throw std::invalid_argument("PlantIntegrator::advance_to: time must not go backwards (at " +
                                std::to_string(core_->t_s) + " s, asked for " + std::to_string(t_s) + " s)");
  if (t_s == core_->t_s) return;
  method_->advance_to(t_s);
}

double PlantIntegrator::time_s() const { return core_->t_s; }
Coordinates PlantIntegrator::coordinates() const { return core_->coordinates; }
const Eigen::VectorXd& PlantIntegrator::forces_N() const { return core_->u; }
double PlantIntegrator::supplied_J() const { return core_->quad[0]; }
double PlantIntegrator::dissipated_J() const { return core_->quad[1]; }
double PlantIntegrator::external_J() const { return core_->quad[2]; }
double PlantIntegrator::initial_hamiltonian_J() const { return core_->h0_J; }
const std::vector<double>& PlantIntegrator::natural_frequencies_rad_s() const { return core_->omega; }
IntegratorStats PlantIntegrator::stats() const { return method_->stats(); }

Eigen::VectorXd PlantIntegrator::state() const {
  const detail::PlantCore& c = *core_;
  if (c.coordinates != Coordinates::kModal) return c.z;
  Eigen::VectorXd v(c.n_dof), eta(c.n_dof), x(c.n);
  for (int i = 0; i < c.n_dof; ++i) {
    v[i] = c.z[2 * i];
    eta[i] = c.z[2 * i + 1];
  }
  x.head(c.n_dof).noalias() = c.MPhi * v;
  x.tail(c.n_dof).noalias() = c.Phi * eta;
  return x;
}

int PlantIntegrator::prepare_output(const Eigen::MatrixXd& C) {
  if (C.cols() != core_->n)
    throw std::invalid_argument("PlantIntegrator::prepare_output: C must have n_state = " + std::to_string(core_->n) +
                                " columns (got " + std::to_string(C.cols()) + ")");
  output_maps_.push_back(core_->coordinates == Coordinates::kModal ? Eigen::MatrixXd(C * core_->T) : C);
  return static_cast<int>(output_maps_.size()) - 1;
}

Eigen::VectorXd PlantIntegrator::output(int handle) const { return output_maps_.at(handle) * core_->z; }

double PlantIntegrator::hamiltonian_J() const {
  const detail::PlantCore& c = *core_;
  if (c.coordinates == Coordinates::kModal) {
    double h = 0.0;
    for (int i = 0; i < c.n_dof; ++i) h += c.z[2 * i] * c.z[2 * i] + c.w2[i] * c.z[2 * i + 1] * c.z[2 * i + 1];
    return 0.5 * h;
  }
  return model::hamiltonian(c.model, c.z);
}

double PlantIntegrator::energy_residual_J() const {
  return hamiltonian_J() + dissipated_J() - supplied_J() - external_J() - core_->h0_J;
}

}  // namespace hil::plant
