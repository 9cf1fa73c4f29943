#pragma once
// The receding-horizon energy-optimal controller (no DDS): every control period, solve the paper's OCP
// (mpc/ocp.hpp) over the horizon from the current state estimate, apply the first input, keep the plan
// to warm-start the next period.
//
//   MpcController mpc(model, config);
//   for each period:  MpcStep step = mpc.step(x_estimate);   // step.force_N is always within the limits
//
// Time budget: the solver runs under an iteration budget derived from the measured cost of one outer
// iteration (a running median), so that a solve ends within config.solve_budget_s. When the budget ends
// before convergence, the best admissible iterate (the solver's iterates are always projected on the box)
// is used and the step reports budget_exhausted; when the result is not finite, the shifted previous plan
// is used (used_shifted_plan). Either way a command within the limits is produced: never nothing.
//
// Actuator health: set_actuator_health() takes the actuators out of the problem whose cylinder is faulty:
// their inputs are held at zero over the horizon (OcpSolver's fixed_inputs; the same problem as removing
// their column of F_u, and it keeps the one prepared OCP, so a fault costs no preparation in the loop) and
// their command is the measured force, clamped to the limits. They come back when healthy again.
// Approximation, stated: the prediction treats a removed actuator's force as zero, not as the measured
// constant; feedback corrects the difference every period.
//
// Smooth inputs (docs/mpc.md, "Smooth inputs"; all off by default): config.supply_form and
// config.input_rate_weight_J, config.input_acceleration_weight_J are the OCP's smoothing terms (mpc/ocp.hpp);
// the rate and acceleration terms' u_-1 is the previous period's planned first command (zero at the start and
// for an excluded actuator).
// config.input_filter_time_constant_s = tau_f > 0 low-passes the command sent: c_k = b c_k-1 + (1 - b) u_k,
// b = exp(-h / tau_f), c_-1 = 0 (an excluded actuator's measured force, or a recorded command, becomes the
// filter's state). With config.input_filter_in_prediction the OCP predicts the filter (the same first-order
// recursion as a cylinder lag, OcpSpec::actuator_time_constants_s = tau_f, from the last command sent); that
// needs ideal actuators and no command delay in the prediction.
//
// Cylinder dynamics and command delay (docs/mpc.md, "Cylinder dynamics and command delay"): with
// config.actuator_time_constants_s (a first-order force lag per cylinder, mpc/ocp.hpp) and/or
// config.command_delay_periods = d > 0 the prediction is augmented. Commands are numbered 0, 1, ... in the
// order sent (step() and record_command(): the mpc/command seq); F(s) is the cylinders' force after they took
// command s, F(s) = a F(s-1) + (1 - a) u_s (F(-1) = 0), and the force acting over the period of the state
// answered by command k is F(k - d). For that state x the controller takes the newest F(s) it knows
// (set_measured_force(): actuators/state, whose seq is the command the cylinders applied), propagates it
// with the commands sent since to F(k-d) .. F(k-1), predicts x d periods ahead under the committed forces
// F(k-d) .. F(k-1) (ModalOcp::simulate), and solves the lagged OCP from there with initial force F(k-1)
// (excluded actuators: 0, as above). Without any measurement the recursion runs on the commands alone
// (exact for the lag model). Without lag and delay none of this runs: the step is the paper's problem.
//
// Reduced prediction model (docs/mpc.md, "Reduced prediction model"; config.prediction_modes = r > 0): the OCP
// is prepared on the model library's modal reduction (model/reduction.hpp, reduce_modal) with r modes and, by
// default, the static correction (the static shapes K^-1 F_u of every actuator and the initial state's shapes,
// Rayleigh-Ritz re-diagonalised). The Galerkin projection on M-orthonormal shapes Phi keeps the structure:
// J_r skew, R_r = diag(Phi^T D Phi, 0) positive semidefinite, Q_r = diag(I, Phi^T K Phi), B_r = [Phi^T F_u; 0],
// so the reduced model is port-Hamiltonian and passive, its H_r(x_r) = H(V x_r) and its collocated output
// y_r = B_r^T Q_r x_r = F_u^T Phi eta' is the supplied energy's output in the cost; W = Q_r (a DOF-subset or
// state-block weight is mapped to x_r by V). The state handed to step() (full estimate or truth, n_state) is
// projected on the kept shapes by the M-orthogonal projection x_r = W^T x (prediction_state()); the command,
// the limits and the actuators are those of the full model. prediction_modes = 0 (the default): the full
// model, as before; r >= n_dof keeps every mode (the same problem in modal coordinates, for tests).
//
// Persistent loads (docs/mpc.md, "Persistent loads"; config.load_prediction, off by default: the paper's
// prediction, which has no load). The prediction model is the structure alone; under wind or ground motion the
// states move by a load it does not have, and from a deflected state it predicts the spring-back. With the
// option a load observer estimates the load from each pair of consecutive states: the generalised force that
// closes the prediction model's momentum equation over the period under the force that acted
// (ModalOcp::load_residual; the acting force: the command sent, or with a lag or delay the force F(k-1-d) of
// the augmented prediction), low-passed with config.load_filter_time_constant_s (0: the last period's), and the
// OCP predicts with it held constant over the horizon, its cost measured about config.load_reference (mpc/ocp.hpp:
// kZero, the unloaded shape: the plan holds against the load; kLoadedEquilibrium: the shifted pH system, the
// plan damps about the loaded shape). A pair is used only when it is one control period apart: with a stamp
// (step()'s stamp_ns) one period +- half a period, and no rejected state (record_command()) between; otherwise
// the estimate is kept. Until the first pair the load is zero.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"

namespace hil::mpc {

// The largest command delay MpcConfig accepts, periods.
inline constexpr int kMaxCommandDelayPeriods = 100;

struct MpcConfig {
  double control_period_s = 0.01;  // h of the prediction grid = the control period
  int horizon_steps = 50;          // N; horizon N h
  ControlCost cost = ControlCost::kSuppliedEnergy;
  double mu = 0.0;                 // for kQuadratic
  StateWeight weight = StateWeight::hamiltonian();
  double solve_budget_s = 0.005;   // wall time allowed per solve
  // Tolerances; max_iterations is the hard cap. In the loop 1e-6 of the energy scale is ample (the plant
  // moves on after one period anyway); hil-ocp solves the paper study to 1e-9.
  OcpSolverOptions solver = [] { OcpSolverOptions o; o.kkt_tol_rel = 1e-6; return o; }();
  // Smooth inputs (the header's prose): the OCP's smoothing terms and the command filter.
  SupplyForm supply_form = SupplyForm::kMidpoint;
  double input_rate_weight_J = 0.0;
  double input_acceleration_weight_J = 0.0;
  double input_filter_time_constant_s = 0.0;
  bool input_filter_in_prediction = false;
  // Actuator model: one force-lag time constant per input, s (empty or all 0: ideal actuators; OcpSpec),
  // and the command delay in whole control periods (0: the command of x(t_k) acts over [t_k, t_k+1)).
  std::vector<double> actuator_time_constants_s{};
  int command_delay_periods = 0;
  // Prediction model (the header's prose): 0 = the full model; r > 0 = the r lowest modes (at most n_dof), with
  // the static correction when prediction_static_correction (adds at most m + 2 shapes).
  int prediction_modes = 0;
  bool prediction_static_correction = true;
  // OcpSpec::explicit_max_variables: the explicit form (H, H^-1, K; 3 (m N)^2 doubles) is prepared when m N is at
  // most this (0: never). A longer horizon (the paper tower at 1 s, m N = 2800) may raise it.
  int explicit_max_variables = OcpSpec{}.explicit_max_variables;
  // Persistent loads (the header's prose): the load observer and the prediction with its estimate.
  bool load_prediction = false;
  LoadReference load_reference = LoadReference::kZero;
  double load_filter_time_constant_s = 0.0;  // >= 0; 0: each period's estimate as it is
  // Planned inputs (packetized predictive control, docs/mpc.md "Planned inputs"): the plan's next plan_rows
  // inputs beyond the command, for a consumer to apply while the next command is late. 0 .. horizon_steps - 1
  // (mpc/command carries at most hil::dds::kMaxPlanRows, idl/command_expiry.hpp).
  int plan_rows = 0;
};

struct MpcStep {
  Eigen::VectorXd force_N;       // the command, |force_N(i)| <= u_max(i), finite
  // m x plan_rows: column j the input planned for the (j+1)-th period after the command's (MpcConfig::plan_rows;
  // within the limits, finite, the command filter continued over them; a faulty actuator's measured force).
  Eigen::MatrixXd plan_N;
  OcpSolution solution;          // of this period's solve
  bool budget_exhausted = false; // stopped by the iteration budget before convergence
  bool overrun = false;          // the solve took longer than solve_budget_s
  bool used_shifted_plan = false;// the solve failed; the previous plan, shifted, was used
  int excluded_actuators = 0;    // actuators out of the problem (faulty)
};

class MpcController final {
 public:
  MpcController(const hil::model::PhModel& model, const MpcConfig& config);
  MpcController(const MpcController&) = delete;
  MpcController& operator=(const MpcController&) = delete;

  // One control period from state estimate x (n_state). Throws std::invalid_argument on a wrong length.
  // stamp_ns: the state's stamp (the load observer uses only pairs one period apart; none: consecutive calls
  // are taken as consecutive periods).
  MpcStep step(const Eigen::VectorXd& x, std::optional<uint64_t> stamp_ns = std::nullopt);

  // healthy(i) false: actuator i leaves the problem and is commanded measured_force_N(i).
  void set_actuator_health(const std::vector<bool>& healthy, const Eigen::VectorXd& measured_force_N);

  // The augmented prediction (above): the cylinders' measured force after they applied command `seq`
  // (actuators/state's force_N and seq). Ignored without lag and delay, for a seq not sent yet, or one
  // older than the newest measurement or than the command history kept. Throws on a wrong length.
  void set_measured_force(uint64_t seq, const Eigen::VectorXd& force_N);
  // A command sent without step() (the loop repeats the previous command for a rejected state): keeps the
  // numbering of the commands equal to the mpc/command seq.
  void record_command(const Eigen::VectorXd& force_N);
  // True when the prediction has a force lag or a delay.
  bool augmented() const { return augmented_; }
  uint64_t commands_sent() const { return commands_sent_; }

  const Eigen::VectorXd& u_max() const { return u_max_; }
  const MpcConfig& config() const { return config_; }
  int n_inputs() const { return static_cast<int>(u_max_.size()); }
  int n_state() const { return model_.n_state(); }

  // The prediction model (above): reduced() when config.prediction_modes > 0. prediction_model() is the model the
  // OCP is prepared on (the full model when not reduced); prediction_state(x) the state the OCP starts from
  // (W^T x, or x); prediction_basis() V (n_state x n_prediction_state: x ~ V x_r; identity when not reduced).
  bool reduced() const { return reduced_; }
  const hil::model::PhModel& prediction_model() const { return reduced_ ? prediction_ : model_; }
  int n_prediction_state() const { return prediction_model().n_state(); }
  Eigen::VectorXd prediction_state(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd prediction_basis() const;
  // Kept eigenmodes and static-correction shapes of the reduced model (n_dof and 0 when not reduced).
  int prediction_eigenmodes() const { return reduced_ ? prediction_eigenmodes_ : model_.n_dof(); }
  int prediction_static_shapes() const { return reduced_ ? prediction_static_shapes_ : 0; }
  const ModalOcp& ocp() const { return *ocp_; }
  // The load observer's estimate (the prediction model's generalised force, n_dof of prediction_model(); zero
  // until the first pair of states, empty without config.load_prediction) and how many pairs it used.
  const Eigen::VectorXd& load_estimate() const { return load_N_; }
  uint64_t load_updates() const { return load_updates_; }

 private:
  hil::model::PhModel model_;
  MpcConfig config_;
  bool reduced_ = false;
  hil::model::PhModel prediction_;   // the reduced model (when reduced_)
  Eigen::MatrixXd lift_, projection_;// V (n_state x n_r) and W^T (n_r x n_state)
  int prediction_eigenmodes_ = 0, prediction_static_shapes_ = 0;
  Eigen::VectorXd u_max_;
  std::vector<bool> healthy_;
  Eigen::VectorXd measured_force_N_;
  std::unique_ptr<ModalOcp> ocp_;    // prepared once (all actuators; faulty ones are fixed inputs)
  Eigen::MatrixXd plan_v_;           // previous plan (scaled), m x N
  std::deque<double> iteration_s_;   // recent wall time per outer iteration
  // Augmented prediction: the last commands sent and the estimated force after each (F(s)), oldest first;
  // history_[j] belongs to command commands_sent_ - history_.size() + j.
  struct Sent {
    Eigen::VectorXd command_N, force_after_N;
    bool measured = false;
  };
  void note_command(const Eigen::VectorXd& command_N);
  Eigen::VectorXd force_after(int64_t seq) const;  // F(seq), zero for seq < 0 or older than the history
  bool augmented_ = false;
  Eigen::ArrayXd lag_a_;             // exp(-h / tau_i)
  uint64_t commands_sent_ = 0;
  std::deque<Sent> history_;
  // Smooth inputs: the previous planned first command (N; the rate term's u_-1), the command filter's factor
  // b and state (the last command sent), and whether the OCP predicts the filter.
  Eigen::VectorXd previous_plan_N_, filter_state_N_;
  double filter_b_ = 0.0;
  bool filter_predicted_ = false;
  // Load observer: the estimate, its filter factor, the previous state (prediction coordinates), its stamp and
  // the commands_sent_ it was answered with.
  void observe_load(const Eigen::VectorXd& x_pred, std::optional<uint64_t> stamp_ns);
  Eigen::VectorXd load_N_, load_prev_x_;
  double load_b_ = 0.0;
  std::optional<uint64_t> load_prev_stamp_;
  uint64_t load_prev_commands_ = 0;
  bool load_have_prev_ = false;
  uint64_t load_updates_ = 0;
};

}  // namespace hil::mpc
