#include "plant_sim/integrator.hpp"

#include "plant_sim/fast_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <arkode/arkode_arkstep.h>
#include <cvodes/cvodes.h>
#include <cvodes/cvodes_ls.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <unsupported/Eigen/MatrixFunctions>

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

struct PlantIntegrator::Impl {
  SUNContext context = nullptr;
  void* cvode = nullptr;
  N_Vector y = nullptr;
  N_Vector yq = nullptr;
  N_Vector abstol = nullptr;
  SUNMatrix jacobian = nullptr;
  SUNLinearSolver solver = nullptr;
  bool initialised = false;
  // ARKODE: state (z, supplied, dissipated, external), its absolute tolerances, band matrix and solver.
  void* arkode = nullptr;
  N_Vector ya = nullptr;
  N_Vector abstol_a = nullptr;
  SUNMatrix jacobian_a = nullptr;
  SUNLinearSolver solver_a = nullptr;

  ~Impl() {
    if (arkode) ARKStepFree(&arkode);
    if (solver_a) SUNLinSolFree(solver_a);
    if (jacobian_a) SUNMatDestroy(jacobian_a);
    if (abstol_a) N_VDestroy(abstol_a);
    if (ya) N_VDestroy(ya);
    if (cvode) CVodeFree(&cvode);
    if (solver) SUNLinSolFree(solver);
    if (jacobian) SUNMatDestroy(jacobian);
    if (abstol) N_VDestroy(abstol);
    if (yq) N_VDestroy(yq);
    if (y) N_VDestroy(y);
    if (context) SUNContext_Free(&context);
  }

  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    static_cast<const PlantIntegrator*>(user)->rhs(t, NV_DATA_S(y), NV_DATA_S(ydot));
    return 0;
  }
  static int quadrature(sunrealtype t, N_Vector y, N_Vector qdot, void* user) {
    static_cast<const PlantIntegrator*>(user)->quadrature_rhs(t, NV_DATA_S(y), NV_DATA_S(qdot));
    return 0;
  }
  // ARKODE: implicit part = the state equation (quadrature rows zero), explicit part = the quadratures.
  static int ark_implicit(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    double* yd = NV_DATA_S(ydot);
    self->rhs(t, NV_DATA_S(y), yd);
    yd[self->n_] = yd[self->n_ + 1] = yd[self->n_ + 2] = 0.0;
    return 0;
  }
  static int ark_explicit(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    double* yd = NV_DATA_S(ydot);
    std::fill(yd, yd + self->n_, 0.0);
    self->quadrature_rhs(t, NV_DATA_S(y), yd + self->n_);
    return 0;
  }
  // The Jacobian is constant (linear system); CVODES calls this only when it decides to refresh it.
  static int band_jacobian(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                           N_Vector) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    SUNMatZero(J);
    for (int i = 0; i < self->n_dof_; ++i) {
      SM_ELEMENT_B(J, 2 * i, 2 * i) = -self->c_[i];
      SM_ELEMENT_B(J, 2 * i, 2 * i + 1) = -self->w2_[i];
      SM_ELEMENT_B(J, 2 * i + 1, 2 * i) = 1.0;
    }
    return 0;
  }
  static int ark_band_jacobian(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void* user, N_Vector a,
                               N_Vector b, N_Vector c) {
    return band_jacobian(t, y, fy, J, user, a, b, c);  // the quadrature rows and columns stay zero
  }
  // Fast path: the Newton matrix I - gamma J written straight into its 2 x 2 blocks (the off-block band entries
  // stay zero from construction), for the block-diagonal solver; saves SUNDIALS' copy and scale-add of the
  // whole band matrix at every setup.
  static void write_newton_blocks(const PlantIntegrator* self, SUNMatrix A, double gamma, int n_rows) {
    for (int i = 0; i < self->n_dof_; ++i) {
      SM_ELEMENT_B(A, 2 * i, 2 * i) = 1.0 + gamma * self->c_[i];
      SM_ELEMENT_B(A, 2 * i, 2 * i + 1) = gamma * self->w2_[i];
      SM_ELEMENT_B(A, 2 * i + 1, 2 * i) = -gamma;
      SM_ELEMENT_B(A, 2 * i + 1, 2 * i + 1) = 1.0;
    }
    for (int k = 2 * self->n_dof_; k < n_rows; ++k) SM_ELEMENT_B(A, k, k) = 1.0;
  }
  static int cv_linsys(sunrealtype, N_Vector, N_Vector, SUNMatrix A, sunbooleantype, sunbooleantype* jcur,
                       sunrealtype gamma, void* user, N_Vector, N_Vector, N_Vector) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    write_newton_blocks(self, A, gamma, self->n_);
    *jcur = SUNTRUE;
    return 0;
  }
  static int ark_linsys(sunrealtype, N_Vector, N_Vector, SUNMatrix A, SUNMatrix, sunbooleantype,
                        sunbooleantype* jcur, sunrealtype gamma, void* user, N_Vector, N_Vector, N_Vector) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    write_newton_blocks(self, A, gamma, self->n_ + 3);
    *jcur = SUNTRUE;
    return 0;
  }
  static int dense_jacobian(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                            N_Vector) {
    const auto* self = static_cast<const PlantIntegrator*>(user);
    const int nd = self->n_dof_;
    SUNMatZero(J);
    double* data = SM_DATA_D(J);  // column-major, n x n
    const int n = self->n_;
    for (int j = 0; j < nd; ++j)
      for (int i = 0; i < nd; ++i) {
        data[j * n + i] = -self->DMinv_(i, j);            // dp'/dp
        data[(nd + j) * n + i] = -self->K_(i, j);         // dp'/dq
        data[j * n + nd + i] = self->Minv_(i, j);         // dq'/dp
      }
    return 0;
  }
};

namespace {
void check(int flag, const char* what) {
  if (flag < 0) {
    std::ostringstream os;
    os << "plant_sim integrator: " << what << " failed with SUNDIALS flag " << flag;
    throw std::runtime_error(os.str());
  }
}
}  // namespace

PlantIntegrator::PlantIntegrator(const model::PhModel& model, IntegratorOptions options,
                                 std::vector<std::shared_ptr<const ExternalLoad>> loads)
    : model_(model), options_(options), loads_(std::move(loads)), impl_(std::make_unique<Impl>()) {
  n_ = model_.n_state();
  n_dof_ = model_.n_dof();
  m_ = model_.n_inputs();
  if (n_ != 2 * n_dof_ || model_.K.rows() != n_dof_ || model_.D.rows() != n_dof_ || model_.Fu.rows() != n_dof_)
    throw std::invalid_argument("PlantIntegrator: inconsistent model '" + model_.name +
                                "': n_state must be 2 n_dof and M, D, K, Fu must have n_dof rows");
  if (!(options_.relative_tolerance > 0.0) || !(options_.absolute_tolerance_fraction > 0.0))
    throw std::invalid_argument("PlantIntegrator: tolerances must be positive");

  // External load patterns, stacked.
  n_signals_ = 0;
  for (const auto& load : loads_) {
    if (!load || load->pattern().rows() != n_dof_)
      throw std::invalid_argument("PlantIntegrator: an external load's pattern must have n_dof rows");
    n_signals_ += load->n_signals();
  }
  Eigen::MatrixXd P(n_dof_, n_signals_);
  {
    int col = 0;
    for (const auto& load : loads_) {
      P.middleCols(col, load->n_signals()) = load->pattern();
      col += load->n_signals();
    }
  }

  // Try the modal coordinates.
  bool modal = false;
  Eigen::MatrixXd Phi;
  if (options_.coordinates != Coordinates::kPhysical) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(model_.K, model_.M);
    if (eig.info() == Eigen::Success) {
      Phi = eig.eigenvectors();  // Phi^T M Phi = I
      const Eigen::MatrixXd Cm = Phi.transpose() * model_.D * Phi;
      bool classical = true;
      for (int j = 0; j < n_dof_ && classical; ++j)
        for (int i = 0; i < n_dof_; ++i) {
          if (i == j) continue;
          const double bound =
              options_.modal_damping_tolerance * std::sqrt(std::abs(Cm(i, i) * Cm(j, j))) + 1e-300;
          if (std::abs(Cm(i, j)) > bound) { classical = false; break; }
        }
      if (classical) {
        modal = true;
        c_ = Cm.diagonal();
        w2_ = eig.eigenvalues().cwiseMax(0.0);
      }
    }
    if (!modal && options_.coordinates == Coordinates::kModal)
      throw std::invalid_argument("PlantIntegrator: model '" + model_.name +
                                  "' is not classically damped (Phi^T D Phi is not diagonal); use "
                                  "Coordinates::kPhysical or kAuto");
  }
  coordinates_ = modal ? Coordinates::kModal : Coordinates::kPhysical;
  if (options_.method == Method::kModalExact && !modal)
    throw std::invalid_argument("PlantIntegrator: the modal-exact method needs a classically damped model in modal "
                                "coordinates ('" + model_.name + "' is not, or kPhysical was asked for); use kCvodes");

  if (modal) {
    T_ = Eigen::MatrixXd::Zero(n_, n_);
    T_inv_ = Eigen::MatrixXd::Zero(n_, n_);
    const Eigen::MatrixXd MPhi = model_.M * Phi;
    for (int i = 0; i < n_dof_; ++i) {
      T_.col(2 * i).head(n_dof_) = MPhi.col(i);
      T_.col(2 * i + 1).tail(n_dof_) = Phi.col(i);
      T_inv_.row(2 * i).head(n_dof_) = Phi.col(i).transpose();
      T_inv_.row(2 * i + 1).tail(n_dof_) = MPhi.col(i).transpose();
    }
    Gu_ = Phi.transpose() * model_.Fu;
    Ge_ = Phi.transpose() * P;
    Phi_ = Phi;
    MPhi_ = MPhi;
    omega_.resize(n_dof_);
    for (int i = 0; i < n_dof_; ++i) omega_[i] = std::sqrt(w2_[i]);
  } else {
    Eigen::LLT<Eigen::MatrixXd> llt(model_.M);
    if (llt.info() != Eigen::Success)
      throw std::invalid_argument("PlantIntegrator: M of model '" + model_.name + "' is not positive definite");
    Minv_ = llt.solve(Eigen::MatrixXd::Identity(n_dof_, n_dof_));
    DMinv_ = model_.D * Minv_;
    K_ = model_.K;
    Sdiss_ = Minv_ * model_.D * Minv_;
    Gu_ = model_.Fu;
    Ge_ = P;
  }

  u_ = Eigen::VectorXd::Zero(m_);
  work_ = Eigen::VectorXd::Zero(n_dof_);
  work2_ = Eigen::VectorXd::Zero(n_dof_);
  s_ = Eigen::VectorXd::Zero(n_signals_);

  // SUNDIALS objects (6.x: every object belongs to a SUNContext).
  check(SUNContext_Create(nullptr, &impl_->context), "SUNContext_Create");
  impl_->y = N_VNew_Serial(n_, impl_->context);
  impl_->yq = N_VNew_Serial(3, impl_->context);
  impl_->abstol = N_VNew_Serial(n_, impl_->context);
  impl_->cvode = CVodeCreate(CV_BDF, impl_->context);
  if (!impl_->y || !impl_->yq || !impl_->abstol || !impl_->cvode)
    throw std::runtime_error("plant_sim integrator: could not allocate the SUNDIALS objects");
  if (options_.fast_kernels) {
    use_fast_serial_ops(impl_->y);
    use_fast_serial_ops(impl_->yq);
    use_fast_serial_ops(impl_->abstol);
  }
  if (modal) {
    impl_->jacobian = SUNBandMatrix(n_, 1, 1, impl_->context);
    impl_->solver = options_.fast_kernels ? make_block_diagonal_solver(impl_->y, n_dof_, impl_->context)
                                          : SUNLinSol_Band(impl_->y, impl_->jacobian, impl_->context);
  } else {
    impl_->jacobian = SUNDenseMatrix(n_, n_, impl_->context);
    impl_->solver = SUNLinSol_Dense(impl_->y, impl_->jacobian, impl_->context);
  }
  if (!impl_->jacobian || !impl_->solver)
    throw std::runtime_error("plant_sim integrator: could not allocate the linear solver");
  SUNMatZero(impl_->jacobian);
  if (options_.method == Method::kArkode) {
    if (!modal)
      throw std::invalid_argument("PlantIntegrator: the ARKODE method needs a classically damped model in modal "
                                  "coordinates ('" + model_.name + "' is not, or kPhysical was asked for); use kCvodes");
    if (options_.max_order != 4 && options_.max_order != 5) options_.max_order = 4;
    impl_->ya = N_VNew_Serial(n_ + 3, impl_->context);
    impl_->abstol_a = N_VNew_Serial(n_ + 3, impl_->context);
    impl_->jacobian_a = SUNBandMatrix(n_ + 3, 1, 1, impl_->context);
    if (!impl_->ya || !impl_->abstol_a || !impl_->jacobian_a)
      throw std::runtime_error("plant_sim integrator: could not allocate the ARKODE objects");
    SUNMatZero(impl_->jacobian_a);
    if (options_.fast_kernels) {
      use_fast_serial_ops(impl_->ya);
      use_fast_serial_ops(impl_->abstol_a);
    }
    impl_->solver_a = options_.fast_kernels ? make_block_diagonal_solver(impl_->ya, n_dof_, impl_->context)
                                            : SUNLinSol_Band(impl_->ya, impl_->jacobian_a, impl_->context);
    if (!impl_->solver_a) throw std::runtime_error("plant_sim integrator: could not allocate the ARKODE linear solver");
  }

  reset(model_.x0.size() == n_ ? model_.x0 : Eigen::VectorXd::Zero(n_), 0.0);
}

PlantIntegrator::~PlantIntegrator() = default;

void PlantIntegrator::reset(const Eigen::VectorXd& x0, double t0_s) {
  if (x0.size() != n_ || !x0.allFinite())
    throw std::invalid_argument("PlantIntegrator::reset: x0 must be finite with n_state = " + std::to_string(n_) +
                                " entries (got " + std::to_string(x0.size()) + ")");
  z_ = coordinates_ == Coordinates::kModal ? Eigen::VectorXd(T_inv_ * x0) : x0;
  t_s_ = t0_s;
  quad_[0] = quad_[1] = quad_[2] = 0.0;
  u_.setZero();
  h0_J_ = hamiltonian_J();
  restarts_ = 0;
  exact_steps_ = 0;
  // ARKODE's counters run on over resets: remember where this run starts.
  arkode_base_ = IntegratorStats{};
  if (options_.method == Method::kArkode && impl_->arkode) {
    arkode_base_ = stats();
    arkode_base_.restarts = 0;
  }
  // The CVODES counters still hold the previous run until the next ReInit: start the totals below them.
  accumulated_ = IntegratorStats{};
  const IntegratorStats stale = stats();
  accumulated_.steps = -stale.steps;
  accumulated_.rhs_evaluations = -stale.rhs_evaluations;
  accumulated_.linear_solver_setups = -stale.linear_solver_setups;
  accumulated_.nonlinear_iterations = -stale.nonlinear_iterations;
  accumulated_.error_test_failures = -stale.error_test_failures;
  accumulated_.jacobian_evaluations = -stale.jacobian_evaluations;

  // Energy-norm absolute tolerances.
  const double e_ref = std::max(h0_J_, options_.energy_floor_J);
  const double a = options_.absolute_tolerance_fraction * std::sqrt(2.0 * e_ref);
  double* tol = NV_DATA_S(impl_->abstol);
  if (coordinates_ == Coordinates::kModal) {
    for (int i = 0; i < n_dof_; ++i) {
      tol[2 * i] = a;
      tol[2 * i + 1] = a / std::max(omega_[i], 1.0);
    }
  } else {
    for (int i = 0; i < n_dof_; ++i) {
      tol[i] = a * std::sqrt(model_.M(i, i));
      tol[n_dof_ + i] = a / std::sqrt(std::max(model_.K(i, i), 1e-300));
    }
  }
  needs_restart_ = true;
}

void PlantIntegrator::set_forces(const Eigen::VectorXd& u_N) {
  if (u_N.size() != m_ || !u_N.allFinite())
    throw std::invalid_argument("PlantIntegrator::set_forces: forces must be finite with n_inputs = " +
                                std::to_string(m_) + " entries (got " + std::to_string(u_N.size()) + ")");
  if (u_N == u_) return;  // unchanged: no discontinuity, keep the BDF history
  u_ = u_N;
  needs_restart_ = true;
}

void PlantIntegrator::restart() {
  std::copy(z_.data(), z_.data() + n_, NV_DATA_S(impl_->y));
  std::copy(quad_, quad_ + 3, NV_DATA_S(impl_->yq));
  // Forcing of the modal velocities (or of p) by the held forces.
  work2_ = Gu_ * u_;
  void* cv = impl_->cvode;
  if (!impl_->initialised) {
    check(CVodeInit(cv, &Impl::rhs, t_s_, impl_->y), "CVodeInit");
    check(CVodeSetUserData(cv, this), "CVodeSetUserData");
    check(CVodeSVtolerances(cv, options_.relative_tolerance, impl_->abstol), "CVodeSVtolerances");
    check(CVodeSetLinearSolver(cv, impl_->solver, impl_->jacobian), "CVodeSetLinearSolver");
    if (coordinates_ == Coordinates::kModal && options_.fast_kernels)
      check(CVodeSetLinSysFn(cv, &Impl::cv_linsys), "CVodeSetLinSysFn");
    else
      check(CVodeSetJacFn(cv, coordinates_ == Coordinates::kModal ? &Impl::band_jacobian : &Impl::dense_jacobian),
            "CVodeSetJacFn");
    check(CVodeSetMaxNumSteps(cv, options_.max_steps_per_call), "CVodeSetMaxNumSteps");
    check(CVodeSetMaxOrd(cv, options_.max_order), "CVodeSetMaxOrd");
    check(CVodeQuadInit(cv, &Impl::quadrature, impl_->yq), "CVodeQuadInit");
    const double e_ref = std::max(h0_J_, options_.energy_floor_J);
    check(CVodeQuadSStolerances(cv, options_.relative_tolerance, options_.absolute_tolerance_fraction * e_ref),
          "CVodeQuadSStolerances");
    check(CVodeSetQuadErrCon(cv, SUNTRUE), "CVodeSetQuadErrCon");
    impl_->initialised = true;
  } else {
    const IntegratorStats before = stats();
    accumulated_.steps = before.steps;
    accumulated_.rhs_evaluations = before.rhs_evaluations;
    accumulated_.linear_solver_setups = before.linear_solver_setups;
    accumulated_.nonlinear_iterations = before.nonlinear_iterations;
    accumulated_.error_test_failures = before.error_test_failures;
    accumulated_.jacobian_evaluations = before.jacobian_evaluations;
    check(CVodeReInit(cv, t_s_, impl_->y), "CVodeReInit");
    check(CVodeQuadReInit(cv, impl_->yq), "CVodeQuadReInit");
    check(CVodeSVtolerances(cv, options_.relative_tolerance, impl_->abstol), "CVodeSVtolerances");
  }
  ++restarts_;
  needs_restart_ = false;
}

void PlantIntegrator::advance_to(double t_s) {
  if (!(t_s >= t_s_))
    throw std::invalid_argument("PlantIntegrator::advance_to: time must not go backwards (at " +
                                std::to_string(t_s_) + " s, asked for " + std::to_string(t_s) + " s)");
  if (t_s == t_s_) return;
  if (options_.method == Method::kModalExact) {
    advance_exact(t_s);
    return;
  }
  if (options_.method == Method::kArkode) {
    advance_arkode(t_s);
    return;
  }
  if (needs_restart_) restart();
  void* cv = impl_->cvode;
  // Stop where the forces may change; in between, CV_NORMAL returns the interpolant at t_s.
  double stop_s = options_.interpolate_outputs && horizon_s_ > t_s ? horizon_s_ : t_s;
  double t_internal = t_s_;
  CVodeGetCurrentTime(cv, &t_internal);
  stop_s = std::max(stop_s, t_internal);  // already integrated further with the same forces
  check(CVodeSetStopTime(cv, stop_s), "CVodeSetStopTime");
  double t_reached = t_s_;
  const int flag = CVode(cv, t_s, impl_->y, &t_reached, CV_NORMAL);
  if (flag < 0) {
    std::ostringstream os;
    os << "plant_sim integrator: CVode failed with flag " << flag << " between t = " << t_s_ << " s and "
       << t_s << " s; loosen the tolerances or check the model";
    throw std::runtime_error(os.str());
  }
  check(CVodeGetQuad(cv, &t_reached, impl_->yq), "CVodeGetQuad");
  std::copy(NV_DATA_S(impl_->y), NV_DATA_S(impl_->y) + n_, z_.data());
  std::copy(NV_DATA_S(impl_->yq), NV_DATA_S(impl_->yq) + 3, quad_);
  t_s_ = t_s;
}

void PlantIntegrator::restart_arkode() {
  double* y = NV_DATA_S(impl_->ya);
  std::copy(z_.data(), z_.data() + n_, y);
  std::copy(quad_, quad_ + 3, y + n_);
  work2_ = Gu_ * u_;
  if (!impl_->arkode) {
    impl_->arkode = ARKStepCreate(&Impl::ark_explicit, &Impl::ark_implicit, t_s_, impl_->ya, impl_->context);
    if (!impl_->arkode) throw std::runtime_error("plant_sim integrator: ARKStepCreate failed");
    void* ark = impl_->arkode;
    check(ARKStepSetUserData(ark, this), "ARKStepSetUserData");
    check(ARKStepSetOrder(ark, options_.max_order), "ARKStepSetOrder");
    // Energy-norm absolute tolerances of the state (as for CVODES), of the quadratures in J.
    const double* tol = NV_DATA_S(impl_->abstol);
    double* tol_a = NV_DATA_S(impl_->abstol_a);
    std::copy(tol, tol + n_, tol_a);
    const double e_ref = std::max(h0_J_, options_.energy_floor_J);
    tol_a[n_] = tol_a[n_ + 1] = tol_a[n_ + 2] = options_.absolute_tolerance_fraction * e_ref;
    check(ARKStepSVtolerances(ark, options_.relative_tolerance, impl_->abstol_a), "ARKStepSVtolerances");
    check(ARKStepSetLinearSolver(ark, impl_->solver_a, impl_->jacobian_a), "ARKStepSetLinearSolver");
    if (options_.fast_kernels)
      check(ARKStepSetLinSysFn(ark, &Impl::ark_linsys), "ARKStepSetLinSysFn");
    else
      check(ARKStepSetJacFn(ark, &Impl::ark_band_jacobian), "ARKStepSetJacFn");
    check(ARKStepSetLinear(ark, 0), "ARKStepSetLinear");  // linear, constant Jacobian: one solve per stage
    check(ARKStepSetDeduceImplicitRhs(ark, SUNTRUE), "ARKStepSetDeduceImplicitRhs");
    check(ARKStepSetMaxNumSteps(ark, options_.max_steps_per_call), "ARKStepSetMaxNumSteps");
  } else {
    // Tolerances may have changed with reset() (another H0).
    const double* tol = NV_DATA_S(impl_->abstol);
    double* tol_a = NV_DATA_S(impl_->abstol_a);
    std::copy(tol, tol + n_, tol_a);
    const double e_ref = std::max(h0_J_, options_.energy_floor_J);
    tol_a[n_] = tol_a[n_ + 1] = tol_a[n_ + 2] = options_.absolute_tolerance_fraction * e_ref;
    check(ARKStepReset(impl_->arkode, t_s_, impl_->ya), "ARKStepReset");
  }
  ++restarts_;
  needs_restart_ = false;
}

void PlantIntegrator::advance_arkode(double t_s) {
  if (needs_restart_) restart_arkode();
  void* ark = impl_->arkode;
  double stop_s = options_.interpolate_outputs && horizon_s_ > t_s ? horizon_s_ : t_s;
  double t_internal = t_s_;
  ARKStepGetCurrentTime(ark, &t_internal);
  stop_s = std::max(stop_s, t_internal);
  check(ARKStepSetStopTime(ark, stop_s), "ARKStepSetStopTime");
  double t_reached = t_s_;
  const int flag = ARKStepEvolve(ark, t_s, impl_->ya, &t_reached, ARK_NORMAL);
  if (flag < 0) {
    std::ostringstream os;
    os << "plant_sim integrator: ARKStepEvolve failed with flag " << flag << " between t = " << t_s_ << " s and "
       << t_s << " s; loosen the tolerances or check the model";
    throw std::runtime_error(os.str());
  }
  const double* y = NV_DATA_S(impl_->ya);
  std::copy(y, y + n_, z_.data());
  std::copy(y + n_, y + n_ + 3, quad_);
  t_s_ = t_s;
}

void PlantIntegrator::advance_exact(double t_s) {
  const double h = t_s - t_s_;
  const int64_t key = static_cast<int64_t>(std::llround(h * 1e9));
  const std::vector<Eigen::Matrix3d>* E = nullptr;
  for (const auto& [k, mats] : exact_cache_)
    if (k == key) E = &mats;
  if (!E) {
    constexpr size_t kCacheSize = 4;  // the loop uses one or two step lengths
    if (exact_cache_.size() >= kCacheSize) exact_cache_.erase(exact_cache_.begin());
    std::vector<Eigen::Matrix3d> mats(n_dof_);
    for (int i = 0; i < n_dof_; ++i) {
      Eigen::Matrix3d a;
      a << -c_[i], -w2_[i], 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0;
      mats[i] = (a * h).exp();
    }
    exact_cache_.emplace_back(key, std::move(mats));
    E = &exact_cache_.back().second;
  }
  // Modal forces over the step: actuators (work2_) plus external loads at the middle of the interval.
  if (needs_restart_) {
    work2_ = Gu_ * u_;
    needs_restart_ = false;
  }
  Eigen::VectorXd ge = Eigen::VectorXd::Zero(n_dof_);
  if (n_signals_ > 0) {
    load_forcing(t_s_ + 0.5 * h);
    ge = work_;
  }
  double supplied = 0.0, external = 0.0, dissipated = 0.0;
  for (int i = 0; i < n_dof_; ++i) {
    const double v = z_[2 * i], eta = z_[2 * i + 1];
    const double g = work2_[i] + ge[i];
    const Eigen::Matrix3d& e = (*E)[i];
    const double v1 = e(0, 0) * v + e(0, 1) * eta + e(0, 2) * g;
    const double eta1 = e(1, 0) * v + e(1, 1) * eta + e(1, 2) * g;
    const double d_eta = eta1 - eta;
    const double d_h = 0.5 * ((v1 * v1 - v * v) + w2_[i] * (eta1 * eta1 - eta * eta));
    supplied += work2_[i] * d_eta;
    external += ge[i] * d_eta;
    dissipated += g * d_eta - d_h;
    z_[2 * i] = v1;
    z_[2 * i + 1] = eta1;
  }
  quad_[0] += supplied;
  quad_[1] += dissipated;
  quad_[2] += external;
  ++exact_steps_;
  t_s_ = t_s;
}

void PlantIntegrator::load_forcing(double t) const {
  int col = 0;
  for (const auto& load : loads_) {
    load->signals(t, s_.segment(col, load->n_signals()));
    col += load->n_signals();
  }
  work_.noalias() = Ge_ * s_;
}

void PlantIntegrator::rhs(double t, const double* z, double* zdot) const {
  // External load signals at t, projected (work_ = forcing on the modal velocities or on p).
  Eigen::Map<Eigen::VectorXd> zd(zdot, n_);
  if (n_signals_ > 0) {
    load_forcing(t);
    work_ += work2_;
  } else {
    work_ = work2_;
  }
  if (coordinates_ == Coordinates::kModal) {
    for (int i = 0; i < n_dof_; ++i) {
      const double v = z[2 * i], eta = z[2 * i + 1];
      zdot[2 * i] = -c_[i] * v - w2_[i] * eta + work_[i];
      zdot[2 * i + 1] = v;
    }
  } else {
    Eigen::Map<const Eigen::VectorXd> p(z, n_dof_), q(z + n_dof_, n_dof_);
    zd.head(n_dof_).noalias() = -DMinv_ * p;
    zd.head(n_dof_).noalias() -= K_ * q;
    zd.head(n_dof_) += work_;
    zd.tail(n_dof_).noalias() = Minv_ * p;
  }
}

void PlantIntegrator::quadrature_rhs(double t, const double* z, double* qdot) const {
  const Eigen::VectorXd& fu = work2_;  // forcing of the held actuator forces
  if (coordinates_ == Coordinates::kModal) {
    double supplied = 0.0, dissipated = 0.0;
    for (int i = 0; i < n_dof_; ++i) {
      const double v = z[2 * i];
      supplied += fu[i] * v;
      dissipated += c_[i] * v * v;
    }
    double external = 0.0;
    if (n_signals_ > 0) {
      load_forcing(t);
      for (int i = 0; i < n_dof_; ++i) external += work_[i] * z[2 * i];
    }
    qdot[0] = supplied;
    qdot[1] = dissipated;
    qdot[2] = external;
  } else {
    Eigen::Map<const Eigen::VectorXd> p(z, n_dof_);
    const Eigen::VectorXd qdot_m_s = Minv_ * p;
    qdot[0] = fu.dot(qdot_m_s);
    qdot[1] = p.dot(Sdiss_ * p);
    double external = 0.0;
    if (n_signals_ > 0) {
      load_forcing(t);
      external = work_.dot(qdot_m_s);
    }
    qdot[2] = external;
  }
}

Eigen::VectorXd PlantIntegrator::state() const {
  if (coordinates_ != Coordinates::kModal) return z_;
  Eigen::VectorXd v(n_dof_), eta(n_dof_), x(n_);
  for (int i = 0; i < n_dof_; ++i) {
    v[i] = z_[2 * i];
    eta[i] = z_[2 * i + 1];
  }
  x.head(n_dof_).noalias() = MPhi_ * v;
  x.tail(n_dof_).noalias() = Phi_ * eta;
  return x;
}

int PlantIntegrator::prepare_output(const Eigen::MatrixXd& C) {
  if (C.cols() != n_)
    throw std::invalid_argument("PlantIntegrator::prepare_output: C must have n_state = " + std::to_string(n_) +
                                " columns (got " + std::to_string(C.cols()) + ")");
  output_maps_.push_back(coordinates_ == Coordinates::kModal ? Eigen::MatrixXd(C * T_) : C);
  return static_cast<int>(output_maps_.size()) - 1;
}

Eigen::VectorXd PlantIntegrator::output(int handle) const { return output_maps_.at(handle) * z_; }

double PlantIntegrator::hamiltonian_J() const {
  if (coordinates_ == Coordinates::kModal) {
    double h = 0.0;
    for (int i = 0; i < n_dof_; ++i) h += z_[2 * i] * z_[2 * i] + w2_[i] * z_[2 * i + 1] * z_[2 * i + 1];
    return 0.5 * h;
  }
  return model::hamiltonian(model_, z_);
}

double PlantIntegrator::energy_residual_J() const {
  return hamiltonian_J() + dissipated_J() - supplied_J() - external_J() - h0_J_;
}

IntegratorStats PlantIntegrator::stats() const {
  IntegratorStats s = accumulated_;
  s.restarts = restarts_;
  if (options_.method == Method::kArkode) {
    if (impl_->arkode) {
      long steps = 0, nfe = 0, nfi = 0, setups = 0, nli = 0, etf = 0, jac = 0;
      ARKStepGetNumSteps(impl_->arkode, &steps);
      ARKStepGetNumRhsEvals(impl_->arkode, &nfe, &nfi);
      ARKStepGetNumLinSolvSetups(impl_->arkode, &setups);
      ARKStepGetNumNonlinSolvIters(impl_->arkode, &nli);
      ARKStepGetNumErrTestFails(impl_->arkode, &etf);
      ARKStepGetNumJacEvals(impl_->arkode, &jac);
      s.steps = steps - arkode_base_.steps;
      s.rhs_evaluations = nfi - arkode_base_.rhs_evaluations;
      s.linear_solver_setups = setups - arkode_base_.linear_solver_setups;
      s.nonlinear_iterations = nli - arkode_base_.nonlinear_iterations;
      s.error_test_failures = etf - arkode_base_.error_test_failures;
      s.jacobian_evaluations = jac - arkode_base_.jacobian_evaluations;
    } else {
      s = IntegratorStats{};
      s.restarts = restarts_;
    }
    return s;
  }
  if (options_.method == Method::kModalExact) {
    IntegratorStats exact;
    exact.steps = exact_steps_;
    return exact;
  }
  if (impl_->initialised) {
    long steps = 0, rhs = 0, setups = 0, nli = 0, etf = 0, jac = 0;
    CVodeGetNumSteps(impl_->cvode, &steps);
    CVodeGetNumRhsEvals(impl_->cvode, &rhs);
    CVodeGetNumLinSolvSetups(impl_->cvode, &setups);
    CVodeGetNumNonlinSolvIters(impl_->cvode, &nli);
    CVodeGetNumErrTestFails(impl_->cvode, &etf);
    CVodeGetNumJacEvals(impl_->cvode, &jac);
    s.steps += steps;
    s.rhs_evaluations += rhs;
    s.linear_solver_setups += setups;
    s.nonlinear_iterations += nli;
    s.error_test_failures += etf;
    s.jacobian_evaluations += jac;
  }
  return s;
}

}  // namespace hil::plant
