#pragma once
// The model the estimators work on: the building's port-Hamiltonian model, reduced by modal truncation,
// discretised with the implicit midpoint rule at the sensor period, with its noise model.
//
//   hil::estimator::EstimationModelOptions options;           // reduced_modes, sample_period_s, process noise
//   hil::estimator::EstimationModel em = hil::estimator::make_estimation_model(full_model, options);
//   // x_r[k+1] = Ad x_r[k] + Bd u[k] + w[k],  w ~ N(0, Qd)      (u: measured cylinder forces, N)
//   // y[k]     = C x_r[k] + v[k],             v ~ N(0, diag(noise_std^2))
//   // x_full  ~= V x_r                                          (what the MPC receives)
//
// Reduction (structure preserving): the generalised eigenproblem K phi = w^2 M phi of the full model,
// mass-normalised (Phi^T M Phi = I), keeping the `reduced_modes` lowest modes. With q = Phi eta and
// p = M q' = M Phi eta', the reduced state is x_r = (eta', eta) and the reduced model is again in pH form
// with M_r = I, K_r = diag(w^2), D_r = Phi^T D Phi, F_u,r = Phi^T F_u, so x_full = V x_r with
// V = diag(M Phi, Phi) and a full state projects back with x_r = W^T x_full, W^T = diag(Phi^T, Phi^T M).
// The reduction is the model library's reduce_modal (model/reduction.hpp).
//
// Balancing: the state the estimators see is x_r scaled entry by entry to unit process noise per step
// (EstimationModel::state_scale); V and Wt include the scaling, so callers only use to_full / to_reduced.
//
// Process noise: an unknown white force on every DOF of the full model, of two-sided power spectral
// density process_noise_N2s (N^2 s, i.e. (N/sqrt(Hz))^2) on each, independent. Projected on the kept modes it
// is a modal force of density process_noise_N2s Phi^T Phi; its covariance over one sample period, Qd, is the
// exact integral int_0^h e^{A_r t} G Qc G^T e^{A_r^T t} dt (Van Loan). Qd is positive definite because the
// force reaches the displacements through the dynamics. It stands for what the model does not know: wind,
// the truncated modes, modelling errors. Measurement noise: the building file's sensor noise_std, plus in
// quadrature the reduced model's error on the building's initial state for each sensor, |C_i (x0 - V W^T x0)|
// (the truncated modes' share of each reading in the design load case), so that the robust loss does not
// take what the reduced model cannot explain for outliers.
//
// Cost: one dense eigen-decomposition of the full model (n_dof^3, about 10 ms for the paper's 152 DOFs) and
// a matrix exponential of size 4 n_r.

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"

namespace hil::estimator {

struct EstimationModelOptions {
  // Number of modes kept (the reduced state has 2 reduced_modes entries); 0 or >= n_dof keeps every DOF
  // (no reduction: V = I, the estimator runs on the full model).
  int reduced_modes = 12;
  // Sample period of the discretisation = the sensor period, s.
  double sample_period_s = 1e-3;
  // Two-sided power spectral density of the unknown force on each DOF of the full model, N^2 s.
  double process_noise_N2s = 100.0;
  // Enrich the kept modes with the static shapes (model/reduction.hpp): exact static response, larger state
  // (paper tower: 82 instead of 24 states, the MHE about 70 ms per estimate instead of 1 ms).
  bool static_correction = false;
  // The truncated modes' response to the known forces, computed alongside the estimator (EstimationModel's
  // truncated_* members below): exact for the forces, no extra estimated state. Needs classical (e.g. Rayleigh)
  // damping and excludes static_correction (whose shapes span part of the same space). Without forces (free
  // decay) it changes nothing.
  bool truncated_response = true;
  // Uncertainty of the initial guess (reset()); the estimators start as time-varying Kalman filters from it.
  //  kFlexibility (reduced models): per kept mode i, independent, displacement std initial_displacement_std_m
  //    (f_1 / f_i)^2 and velocity std initial_velocity_std_m_s (f_1 / f_i) of its M-normalised shape: a static
  //    deflection by unknown modal forces of one size (eta_i = g_i / w_i^2), velocities of the same energy per
  //    mode. Measured on the paper tower from x = 0 in free decay: first-frame error 0.45 mm RMS (8.2 mm uniform).
  //  kUniform: every DOF's displacement (m or rad) and velocity independent with these stds (the old prior:
  //    weakly observed stiff mode combinations get 0.1 m of prior freedom and the first frames err by mm).
  enum class InitialPrior { kFlexibility, kUniform };
  InitialPrior initial_prior = InitialPrior::kFlexibility;
  double initial_displacement_std_m = 0.1;
  double initial_velocity_std_m_s = 0.1;
  // The first frame's estimate (EstimationModel::estimate_first_frame): at the first frame after reset() the
  // estimators take the state from a weighted least-squares (Bayesian) estimate over every mode of the full
  // model, kept and truncated, from that frame's readings with their sensor noise alone (the full model is
  // exact). Its prior: displacements the static deflection q = K^-1 f by unknown independent nodal forces of
  // std first_frame_force_std_N on every translational DOF and moments of first_frame_moment_std_Nm on every
  // rotational one; velocities independent per mode as the flexibility prior's; unknown loads as P0. The kept
  // part and its covariance start the estimator (the frame's readings are not used a second time), the
  // truncated part starts the truncated modes' response (which then decays with their own dynamics). Applies
  // only with truncated_response on a reduced model; otherwise the estimators start from the prior as before.
  // Measured on the paper tower (the flexibility prior over every mode instead: 0.56 mm): docs/estimator.md.
  bool first_frame_estimate = true;
  double first_frame_force_std_N = 1e4;
  double first_frame_moment_std_Nm = 1e3;

  // Unknown loads (input disturbance states; docs/estimator.md "Unknown loads"). kNone (the default) leaves
  // the model exactly as without this option. Otherwise the estimator's state is augmented by n_l load
  // states d acting through fixed nodal patterns P (n_dof x n_l), f = P d, like the known forces (held over a
  // sample period, midpoint rule), driven by white noise: a random walk d[k+1] = d[k] + w_d (time_constant_s
  // = 0) or a first-order Gauss-Markov process d' = -d / tau + w (time_constant_s = tau > 0).
  //  kModes: d_i is a force on mode i of the lowest `count` modes, the nodal pattern M phi_i scaled to unit
  //    Euclidean norm (d_i in N): it acts on mode i alone, so the kept modes carry all of it and the truncated
  //    modes none (the augmented model is exact for such a load). For any spatially smooth load (wind):
  //    its generalised forces on the lowest modes.
  //  kStoreys: one state per storey level, the force on each node of the windward facade at that height along
  //    `direction` (d_j in N per node): the pattern plant_sim's --wind-field loads (plant_sim/excitation.hpp).
  //  kGround: one state, the ground acceleration a_g (m/s^2) along `direction`, pattern -M r (r = 1 on every
  //    DOF of that translation), the load plant_sim's --ground applies.
  // The truncated modes' share of a load (truncated_static, reduced models): quasi-static, the static response
  // K^-1 P d less the kept basis' Phi (Phi^T K Phi)^-1 Phi^T P d, added to the full state's displacements and
  // to the readings (no extra state; the truncated modes are stiff against the loads' frequencies). The
  // local deformation a facade load causes is mostly there.
  // rate_psd: two-sided PSD of the noise that drives d (random walk: E[(d[k+1] - d[k])^2] = rate_psd h), in
  // N^2/s (kModes) or (m/s^2)^2/s (kGround). initial_std: std of d at reset() (the guess is d = 0); for the
  // Gauss-Markov process the stationary std sqrt(rate_psd tau / 2) if that is larger.
  struct UnknownLoad {
    enum class Kind { kNone, kModes, kStoreys, kGround };
    Kind kind = Kind::kNone;
    int count = 2;                  // kModes
    int direction = 0;              // kStoreys: 0 x, 1 y; kGround: 0 x, 1 y, 2 z
    // Reduced modal models: the loads' static response beyond the kept basis in the full state and the
    // readings (below).
    bool truncated_static = true;
    double rate_psd = 1e10;
    double time_constant_s = 0.0;
    double initial_std = 1e4;
  };
  UnknownLoad unknown_load;
};

// "none" | "modes" | "storeys" | "ground"; throws std::invalid_argument otherwise.
EstimationModelOptions::UnknownLoad::Kind parse_unknown_load(const std::string& name);
const char* unknown_load_name(EstimationModelOptions::UnknownLoad::Kind kind);
// The kind's defaults (count, rate_psd, initial_std; random walk), measured on the paper tower
// (docs/estimator.md "Unknown loads").
EstimationModelOptions::UnknownLoad unknown_load_defaults(EstimationModelOptions::UnknownLoad::Kind kind);

// "flexibility" | "uniform"; throws std::invalid_argument otherwise.
EstimationModelOptions::InitialPrior parse_initial_prior(const std::string& name);

// A first-frame reading whose normalised residual after the fit exceeds this is a spike, left out and the fit
// repeated, at most kFirstFrameRefits times (EstimationModel::estimate_first_frame).
inline constexpr double kFirstFrameGate = 10.0;
inline constexpr int kFirstFrameRefits = 6;

struct EstimationModel {
  std::string name;
  double sample_period_s = 0.0;
  double process_noise_N2s = 0.0;
  int n_full = 0;     // full state dimension 2 n_dof
  int n_dof = 0;
  int n_modes = 0;    // kept modes (n_dof when not reduced)
  bool reduced = false;

  // The estimator's state x_s is the reduced modal state x_r = (eta', eta) balanced, x_r = diag(state_scale) x_s,
  // so that each entry has unit process noise per step; every matrix below acts on x_s.
  Eigen::VectorXd state_scale;
  Eigen::MatrixXd V;   // n_full x n: x_full = V x_s
  Eigen::MatrixXd Wt;  // n x n_full: x_r = Wt x_full (Wt V = I)
  Eigen::MatrixXd A;   // n x n continuous-time reduced dynamics (J_r - R_r) Q_r
  Eigen::MatrixXd Ad;  // n x n midpoint discretisation at sample_period_s
  Eigen::MatrixXd Bd;  // n x n_inputs
  Eigen::MatrixXd C;   // n_sensors x n: sensors of the reduced state (C_full V)
  Eigen::MatrixXd Qd;  // n x n process noise covariance over one sample period
  Eigen::MatrixXd P0;  // n x n covariance of the initial guess
  Eigen::VectorXd noise_std;            // n_sensors, the weights' standard deviations: sensor noise and model error
  Eigen::VectorXd sensor_noise_std;     // n_sensors, the building file's noise_std
  Eigen::VectorXd model_error_std;      // n_sensors, the reduced model's error on x0 (see make_estimation_model)
  Eigen::VectorXd mode_frequencies_hz;  // n_modes natural frequencies of the kept modes (undamped)
  std::vector<std::string> sensor_names;

  // Unknown loads (EstimationModelOptions::unknown_load): the last n_loads entries of the estimator's state are
  // the load states d_s, balanced like the rest (d = load_scale .* d_s, in the pattern's unit). V has zero
  // rows for them (the full state holds no load); V's load columns hold their truncated static share (below).
  // Empty without them.
  int n_loads = 0;
  Eigen::MatrixXd load_patterns;  // n_dof x n_loads: nodal force per unit load
  Eigen::VectorXd load_scale;     // n_loads
  Eigen::MatrixXd load_static_share;  // n_dof x n_loads: the truncated share of the static response (or empty)
  // The loads (pattern units) of an estimator state; empty without them.
  Eigen::VectorXd loads(const Eigen::VectorXd& x_s) const {
    return n_loads ? Eigen::VectorXd(load_scale.cwiseProduct(x_s.tail(n_loads))) : Eigen::VectorXd();
  }

  // The truncated modes' forced response (EstimationModelOptions::truncated_response; empty otherwise). The
  // modes the reduction drops, i = 1..rt, each x_t,i = (v_i, eta_i) (modal velocity and displacement, q = Phi_t eta),
  // start at rest at reset() and are driven by the known forces only, stepped exactly over a sample period with
  // the force held (zero-order hold, as the plant applies it): x_t,i[k] = Phi_i x_t,i[k-1] + Gamma_i g_i(u[k]),
  // g = Phi_t^T F_u u. Their share of the readings, C_t x_t, is taken off every reading before the estimator
  // uses it, and their displacements and momenta are added to the full state. With Rayleigh damping the
  // truncated modes do not couple to the kept ones, so y = C V x_s + C_t x_t is exact for the forces.
  struct TruncatedModes {
    Eigen::Matrix<double, Eigen::Dynamic, 4> step;   // rt x 4: Phi_i row-major (v<-v, v<-eta, eta<-v, eta<-eta)
    Eigen::Matrix<double, Eigen::Dynamic, 2> input;  // rt x 2: Gamma_i (v, eta) per unit modal force
    Eigen::MatrixXd modal_force;                     // rt x n_inputs: Phi_t^T F_u
    Eigen::MatrixXd C_v, C_eta;                      // n_sensors x rt: readings of the modal velocities, displacements
    Eigen::MatrixXd V_v, V_eta;                      // n_full x rt: full state (p, q) of them
    Eigen::VectorXd omega_rad_s;                     // rt natural frequencies
  };
  TruncatedModes truncated;
  int truncated_modes() const { return static_cast<int>(truncated.step.rows()); }
  // The truncated state (2 rt: v then eta) one sample period on under the force u (n_inputs).
  void step_truncated(Eigen::VectorXd& xt, const Eigen::VectorXd& u) const;
  // Their readings C_t x_t (n_sensors) and their full state (n_full); zero without truncated modes.
  Eigen::VectorXd truncated_output(const Eigen::VectorXd& xt) const;
  Eigen::VectorXd truncated_full(const Eigen::VectorXd& xt) const;

  // The first frame's estimate (EstimationModelOptions::first_frame_estimate; empty otherwise): the readings
  // of the estimator's state and the truncated modes together, z = (x_s, x_t), y = C z + v with v the building
  // file's sensor noise only, and the prior covariance of z (its mean: the guess for x_s, 0 for x_t).
  struct FirstFrame {
    Eigen::MatrixXd C;  // n_sensors x (n + 2 rt): [C, C_t,v, C_t,eta]
    Eigen::MatrixXd P;  // (n + 2 rt) square: prior covariance of z
  };
  FirstFrame first_frame;
  bool has_first_frame() const { return first_frame.C.size() > 0; }
  struct FirstFrameEstimate {
    Eigen::VectorXd x;   // n: the estimator's state
    Eigen::VectorXd xt;  // 2 rt: the truncated modes' state
    Eigen::MatrixXd P;   // n x n: covariance of x
    int rejected = 0;    // valid readings left out as spikes
  };
  // The estimate of z from one frame's valid readings and the prior (x_s mean `guess`, empty: 0). One frame has
  // no robust loss: the reading with the largest normalised residual, if beyond kFirstFrameGate, is left out and
  // the fit repeated (at most kFirstFrameRefits times). Requires has_first_frame().
  FirstFrameEstimate estimate_first_frame(const Eigen::VectorXd& y, const std::vector<char>& valid,
                                          const Eigen::VectorXd& guess) const;

  int n() const { return static_cast<int>(Ad.rows()); }
  int n_inputs() const { return static_cast<int>(Bd.cols()); }
  int n_sensors() const { return static_cast<int>(C.rows()); }
  Eigen::VectorXd to_full(const Eigen::VectorXd& x_reduced) const { return V * x_reduced; }
  Eigen::VectorXd to_reduced(const Eigen::VectorXd& x_full) const { return Wt * x_full; }
  // Standard deviations of the full state for a reduced covariance P: sqrt(diag(V P V^T)).
  Eigen::VectorXd full_std_dev(const Eigen::MatrixXd& P_reduced) const;
};

// Builds the estimation model. Throws std::invalid_argument, naming what is wrong, when the model has no
// sensors, a sensor has noise_std <= 0 (the estimator needs a finite weight for every sensor: give it a
// noise level in the building file), the sample period or the process noise is not positive, or the
// stiffness matrix is not positive definite (a mechanism: modal reduction needs supports), or truncated_response
// is asked for together with static_correction or for a model without classical damping.
EstimationModel make_estimation_model(const model::PhModel& full, const EstimationModelOptions& options);

}  // namespace hil::estimator
