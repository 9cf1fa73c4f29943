// Method::kArkode of PlantIntegrator (plant_sim/integrator.hpp): SUNDIALS ARKODE, ARKStep ImEx additive
// Runge-Kutta. The linear stiff state equation is the implicit part (linearly implicit with the constant modal
// Jacobian, band or block-diagonal direct solver), the three energy quadratures are extra state components in
// the explicit part (they do not feed back). Modal coordinates only. A force change costs an ARKStepReset.
#include <algorithm>
#include <sstream>
#include <stdexcept>

#include <arkode/arkode_arkstep.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunmatrix/sunmatrix_band.h>

#include "plant_sim/fast_kernels.hpp"
#include "plant_sim/integrator_method.hpp"
#include "plant_sim/integrator_sundials.hpp"

namespace hil::plant::detail {
namespace {

class ArkodeMethod final : public IntegrationMethod {
 public:
  ArkodeMethod(PlantCore& core, const IntegratorOptions& options) : core_(core), options_(options) {
    const int n = core_.n;
    // State (z, supplied, dissipated, external), its absolute tolerances, band matrix and solver.
    y_ = N_VNew_Serial(n + 3, context_.get());
    abstol_ = N_VNew_Serial(n + 3, context_.get());
    jacobian_ = SUNBandMatrix(n + 3, 1, 1, context_.get());
    if (!y_ || !abstol_ || !jacobian_)
      throw std::runtime_error("plant_sim integrator: could not allocate the ARKODE objects");
    SUNMatZero(jacobian_);
    if (options_.fast_kernels) {
      use_fast_serial_ops(y_);
      use_fast_serial_ops(abstol_);
    }
    solver_ = options_.fast_kernels ? make_block_diagonal_solver(y_, core_.n_dof, context_.get())
                                    : SUNLinSol_Band(y_, jacobian_, context_.get());
    if (!solver_) throw std::runtime_error("plant_sim integrator: could not allocate the ARKODE linear solver");
  }

  ~ArkodeMethod() override {
    if (arkode_) ARKStepFree(&arkode_);
    if (solver_) SUNLinSolFree(solver_);
    if (jacobian_) SUNMatDestroy(jacobian_);
    if (abstol_) N_VDestroy(abstol_);
    if (y_) N_VDestroy(y_);
  }

  void reset() override {
    restarts_ = 0;
    // ARKODE's counters run on over resets: remember where this run starts.
    base_ = IntegratorStats{};
    if (arkode_) {
      base_ = stats();
      base_.restarts = 0;
    }
  }

  void advance_to(double t_s) override {
    if (core_.needs_restart) restart();
    void* ark = arkode_;
    double stop_s = options_.interpolate_outputs && core_.horizon_s > t_s ? core_.horizon_s : t_s;
    double t_internal = core_.t_s;
    ARKStepGetCurrentTime(ark, &t_internal);
    stop_s = std::max(stop_s, t_internal);
    check(ARKStepSetStopTime(ark, stop_s), "ARKStepSetStopTime");
    double t_reached = core_.t_s;
    const int flag = ARKStepEvolve(ark, t_s, y_, &t_reached, ARK_NORMAL);
    if (flag < 0) {
      std::ostringstream os;
      os << "plant_sim integrator: ARKStepEvolve failed with flag " << flag << " between t = " << core_.t_s
         << " s and " << t_s << " s; loosen the tolerances or check the model";
      throw std::runtime_error(os.str());
    }
    const double* y = NV_DATA_S(y_);
    std::copy(y, y + core_.n, core_.z.data());
    std::copy(y + core_.n, y + core_.n + 3, core_.quad);
    core_.t_s = t_s;
  }

  IntegratorStats stats() const override {
    IntegratorStats s;
    s.restarts = restarts_;
    if (!arkode_) return s;
    long steps = 0, nfe = 0, nfi = 0, setups = 0, nli = 0, etf = 0, jac = 0;
    ARKStepGetNumSteps(arkode_, &steps);
    ARKStepGetNumRhsEvals(arkode_, &nfe, &nfi);
    ARKStepGetNumLinSolvSetups(arkode_, &setups);
    ARKStepGetNumNonlinSolvIters(arkode_, &nli);
    ARKStepGetNumErrTestFails(arkode_, &etf);
    ARKStepGetNumJacEvals(arkode_, &jac);
    s.steps = steps - base_.steps;
    s.rhs_evaluations = nfi - base_.rhs_evaluations;
    s.linear_solver_setups = setups - base_.linear_solver_setups;
    s.nonlinear_iterations = nli - base_.nonlinear_iterations;
    s.error_test_failures = etf - base_.error_test_failures;
    s.jacobian_evaluations = jac - base_.jacobian_evaluations;
    return s;
  }

 private:
  void restart() {
    const int n = core_.n;
    double* y = NV_DATA_S(y_);
    std::copy(core_.z.data(), core_.z.data() + n, y);
    std::copy(core_.quad, core_.quad + 3, y + n);
    core_.fu = core_.Gu * core_.u;
    // Energy-norm absolute tolerances of the state (as for CVODES), of the quadratures in J; they may have
    // changed with reset() (another H0).
    double* tol = NV_DATA_S(abstol_);
    std::copy(core_.abstol.data(), core_.abstol.data() + n, tol);
    const double e_ref = std::max(core_.h0_J, options_.energy_floor_J);
    tol[n] = tol[n + 1] = tol[n + 2] = options_.absolute_tolerance_fraction * e_ref;
    if (!arkode_) {
      arkode_ = ARKStepCreate(&ArkodeMethod::explicit_part, &ArkodeMethod::implicit_part, core_.t_s, y_,
                              context_.get());
      if (!arkode_) throw std::runtime_error("plant_sim integrator: ARKStepCreate failed");
      void* ark = arkode_;
      check(ARKStepSetUserData(ark, &core_), "ARKStepSetUserData");
      check(ARKStepSetOrder(ark, options_.max_order), "ARKStepSetOrder");
      check(ARKStepSVtolerances(ark, options_.relative_tolerance, abstol_), "ARKStepSVtolerances");
      check(ARKStepSetLinearSolver(ark, solver_, jacobian_), "ARKStepSetLinearSolver");
      if (options_.fast_kernels)
        check(ARKStepSetLinSysFn(ark, &ArkodeMethod::linsys), "ARKStepSetLinSysFn");
      else
        check(ARKStepSetJacFn(ark, &ArkodeMethod::band_jacobian), "ARKStepSetJacFn");
      check(ARKStepSetLinear(ark, 0), "ARKStepSetLinear");  // linear, constant Jacobian: one solve per stage
      check(ARKStepSetDeduceImplicitRhs(ark, SUNTRUE), "ARKStepSetDeduceImplicitRhs");
      check(ARKStepSetMaxNumSteps(ark, options_.max_steps_per_call), "ARKStepSetMaxNumSteps");
    } else {
      check(ARKStepReset(arkode_, core_.t_s, y_), "ARKStepReset");
    }
    ++restarts_;
    core_.needs_restart = false;
  }

  // Implicit part = the state equation (quadrature rows zero), explicit part = the quadratures.
  static int implicit_part(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    const auto* core = static_cast<const PlantCore*>(user);
    double* yd = NV_DATA_S(ydot);
    core->rhs(t, NV_DATA_S(y), yd);
    yd[core->n] = yd[core->n + 1] = yd[core->n + 2] = 0.0;
    return 0;
  }
  static int explicit_part(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    const auto* core = static_cast<const PlantCore*>(user);
    double* yd = NV_DATA_S(ydot);
    std::fill(yd, yd + core->n, 0.0);
    core->quadrature_rhs(t, NV_DATA_S(y), yd + core->n);
    return 0;
  }
  static int band_jacobian(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                           N_Vector) {
    write_modal_band_jacobian(*static_cast<const PlantCore*>(user), J);  // quadrature rows and columns: zero
    return 0;
  }
  static int linsys(sunrealtype, N_Vector, N_Vector, SUNMatrix A, SUNMatrix, sunbooleantype, sunbooleantype* jcur,
                    sunrealtype gamma, void* user, N_Vector, N_Vector, N_Vector) {
    const auto* core = static_cast<const PlantCore*>(user);
    write_newton_blocks(*core, A, gamma, core->n + 3);
    *jcur = SUNTRUE;
    return 0;
  }

  PlantCore& core_;
  IntegratorOptions options_;
  SundialsContext context_;  // declared first: freed after every object of it
  void* arkode_ = nullptr;
  N_Vector y_ = nullptr;
  N_Vector abstol_ = nullptr;
  SUNMatrix jacobian_ = nullptr;
  SUNLinearSolver solver_ = nullptr;
  long restarts_ = 0;
  IntegratorStats base_;  // ARKODE's counters at the last reset()
};

}  // namespace

std::unique_ptr<IntegrationMethod> make_arkode_method(PlantCore& core, IntegratorOptions& options) {
  if (core.coordinates != Coordinates::kModal)
    throw std::invalid_argument("PlantIntegrator: the ARKODE method needs a classically damped model in modal "
                                "coordinates ('" + core.model.name + "' is not, or kPhysical was asked for); use kCvodes");
  if (options.max_order != 4 && options.max_order != 5) options.max_order = 4;
  return std::make_unique<ArkodeMethod>(core, options);
}

}  // namespace hil::plant::detail

