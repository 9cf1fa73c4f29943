// Method::kCvodes of PlantIntegrator (plant_sim/integrator.hpp): SUNDIALS CVODES, variable-order BDF with
// Newton iteration and a direct linear solver (block-diagonal or band in modal coordinates, dense in physical
// ones), the energy account as three error-controlled quadratures; a restart (CVodeReInit) at every force change.
#include <algorithm>
#include <sstream>
#include <stdexcept>

#include <cvodes/cvodes.h>
#include <cvodes/cvodes_ls.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "plant_sim/fast_kernels.hpp"
#include "plant_sim/integrator_method.hpp"
#include "plant_sim/integrator_sundials.hpp"

namespace hil::plant::detail {
namespace {

class CvodesMethod final : public IntegrationMethod {
 public:
  CvodesMethod(PlantCore& core, const IntegratorOptions& options) : core_(core), options_(options) {
    const int n = core_.n;
    const bool modal = core_.coordinates == Coordinates::kModal;
    y_ = N_VNew_Serial(n, context_.get());
    yq_ = N_VNew_Serial(3, context_.get());
    abstol_ = N_VNew_Serial(n, context_.get());
    cvode_ = CVodeCreate(CV_BDF, context_.get());
    if (!y_ || !yq_ || !abstol_ || !cvode_)
      throw std::runtime_error("plant_sim integrator: could not allocate the SUNDIALS objects");
    if (options_.fast_kernels) {
      use_fast_serial_ops(y_);
      use_fast_serial_ops(yq_);
      use_fast_serial_ops(abstol_);
    }
    if (modal) {
      jacobian_ = SUNBandMatrix(n, 1, 1, context_.get());
      solver_ = options_.fast_kernels ? make_block_diagonal_solver(y_, core_.n_dof, context_.get())
                                      : SUNLinSol_Band(y_, jacobian_, context_.get());
    } else {
      jacobian_ = SUNDenseMatrix(n, n, context_.get());
      solver_ = SUNLinSol_Dense(y_, jacobian_, context_.get());
    }
    if (!jacobian_ || !solver_) throw std::runtime_error("plant_sim integrator: could not allocate the linear solver");
    SUNMatZero(jacobian_);
  }

  ~CvodesMethod() override {
    if (cvode_) CVodeFree(&cvode_);
    if (solver_) SUNLinSolFree(solver_);
    if (jacobian_) SUNMatDestroy(jacobian_);
    if (abstol_) N_VDestroy(abstol_);
    if (yq_) N_VDestroy(yq_);
    if (y_) N_VDestroy(y_);
  }

  void reset() override {
    restarts_ = 0;
    // The CVODES counters still hold the previous run until the next ReInit: start the totals below them.
    accumulated_ = IntegratorStats{};
    const IntegratorStats stale = stats();
    accumulated_.steps = -stale.steps;
    accumulated_.rhs_evaluations = -stale.rhs_evaluations;
    accumulated_.linear_solver_setups = -stale.linear_solver_setups;
    accumulated_.nonlinear_iterations = -stale.nonlinear_iterations;
    accumulated_.error_test_failures = -stale.error_test_failures;
    accumulated_.jacobian_evaluations = -stale.jacobian_evaluations;
    std::copy(core_.abstol.data(), core_.abstol.data() + core_.n, NV_DATA_S(abstol_));
  }

  void advance_to(double t_s) override {
    if (core_.needs_restart) restart();
    void* cv = cvode_;
    // Stop where the forces may change; in between, CV_NORMAL returns the interpolant at t_s.
    double stop_s = options_.interpolate_outputs && core_.horizon_s > t_s ? core_.horizon_s : t_s;
    double t_internal = core_.t_s;
    CVodeGetCurrentTime(cv, &t_internal);
    stop_s = std::max(stop_s, t_internal);  // already integrated further with the same forces
    check(CVodeSetStopTime(cv, stop_s), "CVodeSetStopTime");
    double t_reached = core_.t_s;
    const int flag = CVode(cv, t_s, y_, &t_reached, CV_NORMAL);
    if (flag < 0) {
      std::ostringstream os;
      os << "plant_sim integrator: CVode failed with flag " << flag << " between t = " << core_.t_s << " s and "
         << t_s << " s; loosen the tolerances or check the model";
      throw std::runtime_error(os.str());
    }
    check(CVodeGetQuad(cv, &t_reached, yq_), "CVodeGetQuad");
    std::copy(NV_DATA_S(y_), NV_DATA_S(y_) + core_.n, core_.z.data());
    std::copy(NV_DATA_S(yq_), NV_DATA_S(yq_) + 3, core_.quad);
    core_.t_s = t_s;
  }

  IntegratorStats stats() const override {
    IntegratorStats s = accumulated_;
    s.restarts = restarts_;
    if (initialised_) {
      long steps = 0, rhs = 0, setups = 0, nli = 0, etf = 0, jac = 0;
      CVodeGetNumSteps(cvode_, &steps);
      CVodeGetNumRhsEvals(cvode_, &rhs);
      CVodeGetNumLinSolvSetups(cvode_, &setups);
      CVodeGetNumNonlinSolvIters(cvode_, &nli);
      CVodeGetNumErrTestFails(cvode_, &etf);
      CVodeGetNumJacEvals(cvode_, &jac);
      s.steps += steps;
      s.rhs_evaluations += rhs;
      s.linear_solver_setups += setups;
      s.nonlinear_iterations += nli;
      s.error_test_failures += etf;
      s.jacobian_evaluations += jac;
    }
    return s;
  }

 private:
  // Forces are piecewise constant: every change restarts the BDF history at the switching time.
  void restart() {
    std::copy(core_.z.data(), core_.z.data() + core_.n, NV_DATA_S(y_));
    std::copy(core_.quad, core_.quad + 3, NV_DATA_S(yq_));
    // Forcing of the modal velocities (or of p) by the held forces.
    core_.fu = core_.Gu * core_.u;
    void* cv = cvode_;
    if (!initialised_) {
      const bool modal = core_.coordinates == Coordinates::kModal;
      check(CVodeInit(cv, &CvodesMethod::rhs, core_.t_s, y_), "CVodeInit");
      check(CVodeSetUserData(cv, &core_), "CVodeSetUserData");
      check(CVodeSVtolerances(cv, options_.relative_tolerance, abstol_), "CVodeSVtolerances");
      check(CVodeSetLinearSolver(cv, solver_, jacobian_), "CVodeSetLinearSolver");
      if (modal && options_.fast_kernels)
        check(CVodeSetLinSysFn(cv, &CvodesMethod::linsys), "CVodeSetLinSysFn");
      else
        check(CVodeSetJacFn(cv, modal ? &CvodesMethod::band_jacobian : &CvodesMethod::dense_jacobian),
              "CVodeSetJacFn");
      check(CVodeSetMaxNumSteps(cv, options_.max_steps_per_call), "CVodeSetMaxNumSteps");
      check(CVodeSetMaxOrd(cv, options_.max_order), "CVodeSetMaxOrd");
      check(CVodeQuadInit(cv, &CvodesMethod::quadrature, yq_), "CVodeQuadInit");
      const double e_ref = std::max(core_.h0_J, options_.energy_floor_J);
      check(CVodeQuadSStolerances(cv, options_.relative_tolerance, options_.absolute_tolerance_fraction * e_ref),
            "CVodeQuadSStolerances");
      check(CVodeSetQuadErrCon(cv, SUNTRUE), "CVodeSetQuadErrCon");
      initialised_ = true;
    } else {
      const IntegratorStats before = stats();
      accumulated_.steps = before.steps;
      accumulated_.rhs_evaluations = before.rhs_evaluations;
      accumulated_.linear_solver_setups = before.linear_solver_setups;
      accumulated_.nonlinear_iterations = before.nonlinear_iterations;
      accumulated_.error_test_failures = before.error_test_failures;
      accumulated_.jacobian_evaluations = before.jacobian_evaluations;
      check(CVodeReInit(cv, core_.t_s, y_), "CVodeReInit");
      check(CVodeQuadReInit(cv, yq_), "CVodeQuadReInit");
      check(CVodeSVtolerances(cv, options_.relative_tolerance, abstol_), "CVodeSVtolerances");
    }
    ++restarts_;
    core_.needs_restart = false;
  }

  // The C callbacks (user data: the PlantCore).
  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    static_cast<const PlantCore*>(user)->rhs(t, NV_DATA_S(y), NV_DATA_S(ydot));
    return 0;
  }
  static int quadrature(sunrealtype t, N_Vector y, N_Vector qdot, void* user) {
    static_cast<const PlantCore*>(user)->quadrature_rhs(t, NV_DATA_S(y), NV_DATA_S(qdot));
    return 0;
  }
  // The Jacobian is constant (linear system); CVODES calls this only when it decides to refresh it.
  static int band_jacobian(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                           N_Vector) {
    write_modal_band_jacobian(*static_cast<const PlantCore*>(user), J);
    return 0;
  }
  static int linsys(sunrealtype, N_Vector, N_Vector, SUNMatrix A, sunbooleantype, sunbooleantype* jcur,
                    sunrealtype gamma, void* user, N_Vector, N_Vector, N_Vector) {
    const auto* core = static_cast<const PlantCore*>(user);
    write_newton_blocks(*core, A, gamma, core->n);
    *jcur = SUNTRUE;
    return 0;
  }
  static int dense_jacobian(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                            N_Vector) {
    const auto* core = static_cast<const PlantCore*>(user);
    const int nd = core->n_dof;
    SUNMatZero(J);
    double* data = SM_DATA_D(J);  // column-major, n x n
    const int n = core->n;
    for (int j = 0; j < nd; ++j)
      for (int i = 0; i < nd; ++i) {
        data[j * n + i] = -core->DMinv(i, j);     // dp'/dp
        data[(nd + j) * n + i] = -core->K(i, j);  // dp'/dq
        data[j * n + nd + i] = core->Minv(i, j);  // dq'/dp
      }
    return 0;
  }

  PlantCore& core_;
  IntegratorOptions options_;
  SundialsContext context_;  // declared first: freed after every object of it
  void* cvode_ = nullptr;
  N_Vector y_ = nullptr;
  N_Vector yq_ = nullptr;
  N_Vector abstol_ = nullptr;
  SUNMatrix jacobian_ = nullptr;
  SUNLinearSolver solver_ = nullptr;
  bool initialised_ = false;
  long restarts_ = 0;
  IntegratorStats accumulated_;  // counters of CVODES before its last ReInit (which zeroes them)
};

}  // namespace

std::unique_ptr<IntegrationMethod> make_cvodes_method(PlantCore& core, const IntegratorOptions& options) {
  return std::make_unique<CvodesMethod>(core, options);
}

}  // namespace hil::plant::detail
