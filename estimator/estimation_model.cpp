#include "estimator/estimation_model.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <unsupported/Eigen/MatrixFunctions>

#include "model/reduction.hpp"

namespace hil::estimator {

namespace {

// Van Loan (1978): for x' = A x + w with E[w(t) w(s)^T] = Qc delta(t - s), the covariance of the noise
// accumulated over one step h is int_0^h e^{A t} Qc e^{A^T t} dt = E22^T E12 with
// E = exp([[-A, Qc], [0, A^T]] h). exp(-A h) overflows for a stiff A (the static-correction shapes of a
// Rayleigh-damped model decay at up to 1e9 1/s: e^(1e6) at h = 1 ms), so Van Loan is applied to a step
// tau = h / 2^s short enough that |A tau| <= 1, and the step is doubled s times:
//   Q(2 tau) = Q(tau) + e^{A tau} Q(tau) e^{A^T tau},   e^{2 A tau} = (e^{A tau})^2,
// exact in exact arithmetic (scaling and squaring of the integral).
Eigen::MatrixXd discrete_process_noise(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Qc, double h) {
  const Eigen::Index n = A.rows();
  const double norm = (A * h).cwiseAbs().colwise().sum().maxCoeff();
  const int doublings = norm > 1.0 ? static_cast<int>(std::ceil(std::log2(norm))) : 0;
  const double tau = std::ldexp(h, -doublings);
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  F.topLeftCorner(n, n) = -A * tau;
  F.topRightCorner(n, n) = Qc * tau;
  F.bottomRightCorner(n, n) = A.transpose() * tau;
  const Eigen::MatrixXd E = F.exp();
  Eigen::MatrixXd Phi = E.bottomRightCorner(n, n).transpose();  // e^{A tau}
  Eigen::MatrixXd Qd = Phi * E.topRightCorner(n, n);
  Qd = 0.5 * (Qd + Qd.transpose());
  for (int i = 0; i < doublings; ++i) {
    Qd += Phi * Qd * Phi.transpose();
    Qd = 0.5 * (Qd + Qd.transpose());
    Phi = Phi * Phi;
  }
  return Qd;
}

// The modes beyond the r kept ones, each stepped exactly over h with its modal force held: the exponential of
// [[-c, -w^2, 1], [1, 0, 0], [0, 0, 0]] h gives Phi_i (top left 2 x 2) and Gamma_i (top right column).
EstimationModel::TruncatedModes truncated_modes(const model::PhModel& full, int r, double h) {
  const model::ModalBasis modes = model::modal_analysis(full);
  const int n = full.n_dof();
  const int rt = n - r;
  EstimationModel::TruncatedModes t;
  const Eigen::MatrixXd Phi_t = modes.Phi.rightCols(rt);
  const Eigen::MatrixXd Dt = Phi_t.transpose() * full.D * Phi_t;
  const Eigen::VectorXd c = Dt.diagonal();
  for (int i = 0; i < rt; ++i)
    for (int j = 0; j < rt; ++j)
      if (i != j && std::abs(Dt(i, j)) > 1e-8 * std::sqrt(std::abs(c(i) * c(j))))
        throw std::invalid_argument("estimation model of '" + full.name +
                                    "': truncated_response needs classical damping (e.g. Rayleigh); the truncated "
                                    "modes couple through D");
  t.step.resize(rt, 4);
  t.input.resize(rt, 2);
  for (int i = 0; i < rt; ++i) {
    const double w = modes.omega_rad_s(r + i);
    Eigen::Matrix3d F;
    F << -c(i), -w * w, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0;
    const Eigen::Matrix3d E = (F * h).exp();
    t.step.row(i) << E(0, 0), E(0, 1), E(1, 0), E(1, 1);
    t.input.row(i) << E(0, 2), E(1, 2);
  }
  t.modal_force = Phi_t.transpose() * full.Fu;
  // Full state (p, q): p = M q' = M Phi_t v, q = Phi_t eta.
  Eigen::MatrixXd V_v = Eigen::MatrixXd::Zero(2 * n, rt), V_eta = Eigen::MatrixXd::Zero(2 * n, rt);
  V_v.topRows(n) = full.M * Phi_t;
  V_eta.bottomRows(n) = Phi_t;
  t.C_v = full.C * V_v;
  t.C_eta = full.C * V_eta;
  t.V_v = std::move(V_v);
  t.V_eta = std::move(V_eta);
  t.omega_rad_s = modes.omega_rad_s.tail(rt);
  return t;
}

}  // namespace

Eigen::VectorXd EstimationModel::full_std_dev(const Eigen::MatrixXd& P_reduced) const {
  const Eigen::MatrixXd VP = V * P_reduced;
  return (VP.cwiseProduct(V)).rowwise().sum().cwiseMax(0.0).cwiseSqrt();
}

void EstimationModel::step_truncated(Eigen::VectorXd& xt, const Eigen::VectorXd& u) const {
  const int rt = truncated_modes();
  if (rt == 0) return;
  const Eigen::VectorXd g = truncated.modal_force * u;
  for (int i = 0; i < rt; ++i) {
    const double v = xt(i), eta = xt(rt + i);
    xt(i) = truncated.step(i, 0) * v + truncated.step(i, 1) * eta + truncated.input(i, 0) * g(i);
    xt(rt + i) = truncated.step(i, 2) * v + truncated.step(i, 3) * eta + truncated.input(i, 1) * g(i);
  }
}

Eigen::VectorXd EstimationModel::truncated_output(const Eigen::VectorXd& xt) const {
  const int rt = truncated_modes();
  if (rt == 0) return Eigen::VectorXd::Zero(n_sensors());
  return truncated.C_v * xt.head(rt) + truncated.C_eta * xt.tail(rt);
}

Eigen::VectorXd EstimationModel::truncated_full(const Eigen::VectorXd& xt) const {
  const int rt = truncated_modes();
  if (rt == 0) return Eigen::VectorXd::Zero(n_full);
  return truncated.V_v * xt.head(rt) + truncated.V_eta * xt.tail(rt);
}

EstimationModel::FirstFrameEstimate EstimationModel::estimate_first_frame(const Eigen::VectorXd& y,
                                                                          const std::vector<char>& valid,
                                                                          const Eigen::VectorXd& guess) const {
  if (!has_first_frame()) throw std::logic_error("estimate_first_frame: the model has no first-frame estimate");
  const int n_s = n(), nz = static_cast<int>(first_frame.C.cols()), ns = n_sensors();
  Eigen::VectorXd z0 = Eigen::VectorXd::Zero(nz);
  if (guess.size() == n_s) z0.head(n_s) = guess;
  std::vector<char> use(valid.begin(), valid.end());
  FirstFrameEstimate out;
  Eigen::VectorXd z = z0;
  for (int attempt = 0; attempt <= kFirstFrameRefits; ++attempt) {
    std::vector<int> idx;
    for (int i = 0; i < ns; ++i)
      if (use[static_cast<size_t>(i)]) idx.push_back(i);
    const int m = static_cast<int>(idx.size());
    Eigen::MatrixXd Cv(m, nz);
    Eigen::VectorXd rv(m), r_var(m);
    for (int k = 0; k < m; ++k) {
      Cv.row(k) = first_frame.C.row(idx[static_cast<size_t>(k)]);
      rv(k) = y(idx[static_cast<size_t>(k)]);
      r_var(k) = std::pow(sensor_noise_std(idx[static_cast<size_t>(k)]), 2);
    }
    const Eigen::MatrixXd PCt = first_frame.P * Cv.transpose();
    Eigen::MatrixXd S = Cv * PCt;
    S.diagonal() += r_var;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
    const Eigen::MatrixXd K = ldlt.solve(PCt.transpose()).transpose();  // nz x m
    z = z0 + K * (rv - Cv * z0);
    // Covariance of x_s (Joseph form, the kept rows only): A P A^T + K R K^T with A = [I 0] - K_s Cv.
    Eigen::MatrixXd A = -K.topRows(n_s) * Cv;
    A.leftCols(n_s).diagonal().array() += 1.0;
    out.P = A * first_frame.P * A.transpose() + K.topRows(n_s) * r_var.asDiagonal() * K.topRows(n_s).transpose();
    out.P = 0.5 * (out.P + out.P.transpose());
    // Spikes, by the largest normalised residual: the fit's residuals e = R S^-1 (y - C z0) have covariance
    // R S^-1 R, so e_i / std(e_i) = (S^-1 nu)_i / sqrt((S^-1)_ii) is N(0, 1) for a clean reading; a precise
    // reading's spike is mostly absorbed by the fit, its raw residual small, its normalised one not. The
    // largest beyond kFirstFrameGate is left out and the fit repeated.
    if (attempt == kFirstFrameRefits || m == 0) break;
    const Eigen::VectorXd w = ldlt.solve(rv - Cv * z0);
    const Eigen::VectorXd s_inv_diag = ldlt.solve(Eigen::MatrixXd::Identity(m, m)).diagonal();
    int worst = -1;
    double worst_r = kFirstFrameGate;
    for (int k = 0; k < m; ++k) {
      const double r = std::abs(w(k)) / std::sqrt(std::max(s_inv_diag(k), 1e-300));
      if (r > worst_r) {
        worst_r = r;
        worst = k;
      }
    }
    if (worst < 0) break;
    use[static_cast<size_t>(idx[static_cast<size_t>(worst)])] = 0;
    ++out.rejected;
  }
  out.x = z.head(n_s);
  out.xt = z.tail(nz - n_s);
  return out;
}

EstimationModelOptions::InitialPrior parse_initial_prior(const std::string& name) {
  if (name == "flexibility") return EstimationModelOptions::InitialPrior::kFlexibility;
  if (name == "uniform") return EstimationModelOptions::InitialPrior::kUniform;
  throw std::invalid_argument("initial prior '" + name + "' is unknown; use flexibility or uniform");
}

EstimationModelOptions::UnknownLoad::Kind parse_unknown_load(const std::string& name) {
  using Kind = EstimationModelOptions::UnknownLoad::Kind;
  if (name == "none") return Kind::kNone;
  if (name == "modes") return Kind::kModes;
  if (name == "storeys") return Kind::kStoreys;
  if (name == "ground") return Kind::kGround;
  throw std::invalid_argument("unknown load '" + name + "' is unknown; use none, modes, storeys or ground");
}

const char* unknown_load_name(EstimationModelOptions::UnknownLoad::Kind kind) {
  using Kind = EstimationModelOptions::UnknownLoad::Kind;
  switch (kind) {
    case Kind::kNone: return "none";
    case Kind::kModes: return "modes";
    case Kind::kStoreys: return "storeys";
    case Kind::kGround: return "ground";
  }
  return "?";
}

EstimationModelOptions::UnknownLoad unknown_load_defaults(EstimationModelOptions::UnknownLoad::Kind kind) {
  using Kind = EstimationModelOptions::UnknownLoad::Kind;
  EstimationModelOptions::UnknownLoad u;
  u.kind = kind;
  if (kind == Kind::kModes) {
    u.count = 2;
    u.rate_psd = 1e10;   // N^2/s
    u.initial_std = 1e4; // N
  } else if (kind == Kind::kStoreys) {
    u.count = 0;         // one per storey level
    u.rate_psd = 1e6;    // N^2/s per node
    u.initial_std = 1e3; // N per node
  } else if (kind == Kind::kGround) {
    u.count = 1;
    u.rate_psd = 1e2;    // (m/s^2)^2/s
    u.initial_std = 1.0; // m/s^2
  }
  return u;
}

namespace {

// The nodal patterns of the unknown loads (EstimationModelOptions::UnknownLoad), n_dof x n_l.
Eigen::MatrixXd unknown_load_patterns(const model::PhModel& full, const EstimationModelOptions::UnknownLoad& o,
                                      int kept_modes) {
  using Kind = EstimationModelOptions::UnknownLoad::Kind;
  const int n_dof = full.n_dof();
  if (o.kind == Kind::kModes) {
    if (o.count < 1 || o.count > kept_modes)
      throw std::invalid_argument("estimation model of '" + full.name + "': unknown_load modes needs a count of 1.." +
                                  std::to_string(kept_modes) + " (the kept modes), got " + std::to_string(o.count));
    const model::ModalBasis modes = model::modal_analysis(full);
    Eigen::MatrixXd P = full.M * modes.Phi.leftCols(o.count);
    for (int i = 0; i < o.count; ++i) P.col(i).normalize();
    return P;
  }
  if (o.kind == Kind::kStoreys) {
    // The windward facade for a wind along the direction (as plant_sim's windward_facade_nodes,
    // plant_sim/excitation.hpp): the nodes above the lowest whose coordinate along it is the smallest, with a
    // free DOF along it; one pattern per height (1 mm), a unit force on each of its nodes.
    if (o.direction < 0 || o.direction > 1)
      throw std::invalid_argument("estimation model: unknown_load storeys direction must be 0 (x) or 1 (y)");
    if (static_cast<int>(full.dofs.size()) != n_dof || full.nodes.empty())
      throw std::invalid_argument("estimation model of '" + full.name +
                                  "': unknown_load storeys needs the model's node coordinates and DOF labels");
    double zmin = full.nodes[0].z(), cmin = full.nodes[0][o.direction];
    for (const auto& p : full.nodes) {
      zmin = std::min(zmin, p.z());
      cmin = std::min(cmin, p[o.direction]);
    }
    std::map<long, std::vector<int>> by_height;  // height in mm -> DOFs
    for (int i = 0; i < n_dof; ++i) {
      const auto& d = full.dofs[static_cast<size_t>(i)];
      const auto& p = full.nodes[static_cast<size_t>(d.node)];
      if (d.component == o.direction && p.z() > zmin + 1e-6 && std::abs(p[o.direction] - cmin) < 1e-6)
        by_height[std::lround((p.z() - zmin) * 1e3)].push_back(i);
    }
    if (by_height.empty())
      throw std::invalid_argument("estimation model of '" + full.name + "': no windward facade nodes found");
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n_dof, static_cast<Eigen::Index>(by_height.size()));
    int j = 0;
    for (const auto& [z_mm, dofs] : by_height) {
      for (int dof : dofs) P(dof, j) = 1.0;
      ++j;
    }
    return P;
  }
  // kGround: -M r.
  if (o.direction < 0 || o.direction > 2)
    throw std::invalid_argument("estimation model: unknown_load ground direction must be 0 (x), 1 (y) or 2 (z)");
  if (static_cast<int>(full.dofs.size()) != n_dof)
    throw std::invalid_argument("estimation model of '" + full.name +
                                "': unknown_load ground needs the model's DOF labels (an imported model has none)");
  Eigen::VectorXd r = Eigen::VectorXd::Zero(n_dof);
  for (int i = 0; i < n_dof; ++i)
    if (full.dofs[static_cast<size_t>(i)].component == o.direction) r(i) = 1.0;
  if (r.sum() == 0.0)
    throw std::invalid_argument("estimation model of '" + full.name + "': no free DOF along the ground direction");
  return -(full.M * r);
}

// Augments the balanced model by the unknown-load states (docs/estimator.md "Unknown loads"). basis: the
// reduction's Phi (n_dof x r) or empty for the full model; A_work: the unbalanced continuous dynamics whose
// midpoint discretisation is em.Ad, on x_r = (p_r, eta) or (p, q).
void add_unknown_loads(EstimationModel& em, const model::PhModel& full, const EstimationModelOptions& options,
                       const Eigen::MatrixXd& basis, const Eigen::MatrixXd& A_work) {
  const auto& o = options.unknown_load;
  const double h = options.sample_period_s;
  if (!(o.rate_psd > 0.0) || !std::isfinite(o.rate_psd) || !(o.initial_std > 0.0) || !(o.time_constant_s >= 0.0))
    throw std::invalid_argument("estimation model: unknown_load needs rate_psd > 0, initial_std > 0 and "
                                "time_constant_s >= 0");
  const Eigen::MatrixXd P = unknown_load_patterns(full, o, em.n_modes);
  const int nl = static_cast<int>(P.cols());
  const int n = em.n();
  const int nr = static_cast<int>(A_work.rows());
  // Continuous input of the loads on the unbalanced state: the momenta get basis^T P d.
  Eigen::MatrixXd Bc = Eigen::MatrixXd::Zero(nr, nl);
  Bc.topRows(nr / 2) = basis.size() ? Eigen::MatrixXd(basis.transpose() * P) : P;
  // Midpoint rule with the load held over the step, as for the known forces: (I - h/2 A)^-1 h Bc.
  const Eigen::MatrixXd Bd =
      (Eigen::MatrixXd::Identity(nr, nr) - 0.5 * h * A_work).partialPivLu().solve(h * Bc);
  const double a = o.time_constant_s > 0.0 ? std::exp(-h / o.time_constant_s) : 1.0;
  const double q = o.time_constant_s > 0.0 ? 0.5 * o.rate_psd * o.time_constant_s * (1.0 - a * a) : o.rate_psd * h;
  const double stationary = o.time_constant_s > 0.0 ? std::sqrt(0.5 * o.rate_psd * o.time_constant_s) : 0.0;
  const double t_l = std::sqrt(q);  // balanced: unit noise per step
  const double sd0 = std::max(o.initial_std, stationary) / t_l;
  const Eigen::VectorXd& t = em.state_scale;
  const int m = n + nl;
  auto grow = [&](Eigen::MatrixXd& X, int rows, int cols) {
    Eigen::MatrixXd Y = Eigen::MatrixXd::Zero(rows, cols);
    Y.topLeftCorner(X.rows(), X.cols()) = X;
    X = std::move(Y);
  };
  grow(em.A, m, m);
  em.A.topRightCorner(n, nl) = t.cwiseInverse().asDiagonal() * Bc * t_l;
  if (o.time_constant_s > 0.0) em.A.bottomRightCorner(nl, nl).diagonal().setConstant(-1.0 / o.time_constant_s);
  grow(em.Ad, m, m);
  em.Ad.topRightCorner(n, nl) = t.cwiseInverse().asDiagonal() * Bd * t_l;
  em.Ad.bottomRightCorner(nl, nl).diagonal().setConstant(a);
  grow(em.Bd, m, em.Bd.cols());
  grow(em.V, em.V.rows(), m);
  if (basis.size() && o.truncated_static) {
    // What the reduced basis misses of the loads' static response, K^-1 P - Phi (Phi^T K Phi)^-1 Phi^T P:
    // the truncated modes' share, quasi-static (they are stiff against the loads' frequencies), in the full
    // state's displacements and so in the readings. Zero for kModes (M phi_i is M-orthogonal to them).
    const Eigen::MatrixXd KP = full.K.ldlt().solve(P);
    const Eigen::MatrixXd Kr = basis.transpose() * full.K * basis;
    const Eigen::MatrixXd S = KP - basis * Kr.ldlt().solve(basis.transpose() * P);
    em.V.block(em.n_dof, n, em.n_dof, nl) = S * t_l;
    em.load_static_share = S;
  }
  grow(em.C, em.C.rows(), m);
  em.C.rightCols(nl) = full.C * em.V.rightCols(nl);
  grow(em.Wt, m, em.Wt.cols());
  grow(em.Qd, m, m);
  em.Qd.bottomRightCorner(nl, nl).diagonal().setOnes();
  grow(em.P0, m, m);
  em.P0.bottomRightCorner(nl, nl).diagonal().setConstant(sd0 * sd0);
  Eigen::VectorXd scale(m);
  scale << t, Eigen::VectorXd::Constant(nl, t_l);
  em.state_scale = scale;
  em.n_loads = nl;
  em.load_patterns = P;
  em.load_scale = Eigen::VectorXd::Constant(nl, t_l);
}

}  // namespace

EstimationModel make_estimation_model(const model::PhModel& full, const EstimationModelOptions& options) {
  const int n_dof = full.n_dof();
  const int n_full = full.n_state();
  if (full.n_sensors() == 0 || full.C.cols() != n_full)
    throw std::invalid_argument("estimation model of '" + full.name + "': the model has no sensor output matrix C (" +
                                std::to_string(full.C.rows()) + " x " + std::to_string(full.C.cols()) +
                                ", need n_sensors x " + std::to_string(n_full) + "); add sensors to the building file");
  if (static_cast<int>(full.sensors.size()) != full.n_sensors())
    throw std::invalid_argument("estimation model of '" + full.name + "': " + std::to_string(full.sensors.size()) +
                                " sensor descriptions for " + std::to_string(full.n_sensors()) + " rows of C");
  for (const auto& s : full.sensors)
    if (!(s.noise_std > 0.0) || !std::isfinite(s.noise_std))
      throw std::invalid_argument("estimation model: sensor '" + s.name + "' has noise_std " +
                                  std::to_string(s.noise_std) +
                                  "; the estimator weights every sensor by 1/noise_std, give it a positive noise level");
  if (!(options.sample_period_s > 0.0) || !std::isfinite(options.sample_period_s))
    throw std::invalid_argument("estimation model: sample_period_s must be positive and finite (the sensor period)");
  if (!(options.process_noise_N2s > 0.0) || !std::isfinite(options.process_noise_N2s))
    throw std::invalid_argument("estimation model: process_noise_N2s must be positive and finite");

  if (options.truncated_response && options.static_correction)
    throw std::invalid_argument("estimation model: truncated_response and static_correction exclude each other (the "
                                "static shapes span part of the truncated modes); choose one");
  EstimationModel em;
  em.name = full.name;
  em.sample_period_s = options.sample_period_s;
  em.process_noise_N2s = options.process_noise_N2s;
  em.n_full = n_full;
  em.n_dof = n_dof;
  em.noise_std.resize(full.n_sensors());
  for (int i = 0; i < full.n_sensors(); ++i) {
    em.noise_std(i) = full.sensors[i].noise_std;
    em.sensor_names.push_back(full.sensors[i].name);
  }

  const bool reduce = options.reduced_modes > 0 && options.reduced_modes < n_dof;
  em.reduced = reduce;
  model::PhModel work;
  Eigen::MatrixXd Qc;  // continuous process-noise density on the estimator's state
  Eigen::MatrixXd basis;  // the reduction's Phi (empty: the full model), for the unknown loads
  if (reduce) {
    model::ReductionOptions ro;
    ro.n_modes = options.reduced_modes;
    ro.static_correction = options.static_correction;
    model::ReducedModel red;
    try {
      red = model::reduce_modal(full, ro);
    } catch (const std::exception& e) {
      throw std::invalid_argument("estimation model of '" + full.name + "': modal reduction failed: " + e.what());
    }
    const int r = static_cast<int>(red.Phi.cols());
    em.n_modes = r;
    em.mode_frequencies_hz = red.frequencies_hz;
    work = red.model;
    em.V = red.V;
    em.Wt = red.W.transpose();
    // The unknown nodal force f reaches the reduced momenta as Phi^T f.
    Qc = Eigen::MatrixXd::Zero(2 * r, 2 * r);
    Qc.topLeftCorner(r, r) = options.process_noise_N2s * red.Phi.transpose() * red.Phi;
    if (options.truncated_response) em.truncated = truncated_modes(full, r, options.sample_period_s);
    if (options.unknown_load.kind != EstimationModelOptions::UnknownLoad::Kind::kNone) basis = red.Phi;
  } else {
    em.n_modes = n_dof;
    em.mode_frequencies_hz = model::natural_frequencies_hz(full);
    work = full;
    em.V = Eigen::MatrixXd::Identity(n_full, n_full);
    em.Wt = Eigen::MatrixXd::Identity(n_full, n_full);
    Qc = Eigen::MatrixXd::Zero(n_full, n_full);
    Qc.topLeftCorner(n_dof, n_dof) = options.process_noise_N2s * Eigen::MatrixXd::Identity(n_dof, n_dof);
  }
  em.A = work.A();
  const model::MidpointDiscretisation d = model::discretise_midpoint(work, options.sample_period_s);
  em.Ad = d.Ad;
  em.Bd = d.Bd;
  em.C = full.C * em.V;
  // What the reduced model cannot explain counts as sensor noise: each sensor's error on the building's
  // initial state, |C_i (x0 - V W^T x0)|, is added in quadrature to its noise_std. Without it the most
  // precise sensors (strokes, strains) see the truncated modes as many-sigma residuals, which a robust
  // loss would take for outliers. Zero for the full model or a model at rest.
  em.sensor_noise_std = em.noise_std;
  if (reduce && full.x0.size() == n_full) {
    const Eigen::VectorXd truncated = full.C * (full.x0 - em.V * (em.Wt * full.x0));
    em.model_error_std = truncated.cwiseAbs();
    em.noise_std = (em.noise_std.array().square() + em.model_error_std.array().square()).sqrt();
  } else {
    em.model_error_std = Eigen::VectorXd::Zero(full.n_sensors());
  }
  em.Qd = discrete_process_noise(em.A, Qc, options.sample_period_s);
  // Balance the state: x_r = T x_s with T = diag(sqrt(diag(Qd))), so every entry of the estimator's state
  // gets unit process noise per step. Without it, momenta and displacements differ by ~1e7 in variance
  // (h^2 / 3 between the blocks) and the Riccati solution loses the displacement block to round-off.
  const Eigen::VectorXd t = em.Qd.diagonal().cwiseSqrt();
  if (!(t.minCoeff() > 0.0))
    throw std::invalid_argument("estimation model: the process-noise covariance Qd has a zero diagonal entry "
                                "(process_noise_N2s too small for the sample period?)");
  const Eigen::VectorXd t_inv = t.cwiseInverse();
  em.V = em.V * t.asDiagonal();
  em.Wt = t_inv.asDiagonal() * em.Wt;
  em.A = t_inv.asDiagonal() * em.A * t.asDiagonal();
  em.Ad = t_inv.asDiagonal() * em.Ad * t.asDiagonal();
  em.Bd = t_inv.asDiagonal() * em.Bd;
  em.C = em.C * t.asDiagonal();
  em.Qd = t_inv.asDiagonal() * em.Qd * t_inv.asDiagonal();
  em.Qd = 0.5 * (em.Qd + em.Qd.transpose());
  em.state_scale = t;
  // Initial uncertainty of the guess: independent displacements and velocities of every full DOF,
  // P0_full = blkdiag(sv^2 M M, sq^2 I) (p = M q'), projected on the estimator's state.
  if (!(options.initial_displacement_std_m > 0.0) || !(options.initial_velocity_std_m_s > 0.0))
    throw std::invalid_argument("estimation model: initial_displacement_std_m and initial_velocity_std_m_s must be positive");
  if (reduce && options.initial_prior == EstimationModelOptions::InitialPrior::kFlexibility) {
    // Modal: x_r = (eta', eta), so P0_r = diag(v_i^2, eta_i^2), scaled to the balanced state.
    const int r = em.n_modes;
    Eigen::VectorXd sd(2 * r);
    for (int i = 0; i < r; ++i) {
      const double ratio = em.mode_frequencies_hz(0) / em.mode_frequencies_hz(i);
      sd(i) = options.initial_velocity_std_m_s * ratio / t(i);
      sd(r + i) = options.initial_displacement_std_m * ratio * ratio / t(r + i);
    }
    em.P0 = sd.array().square().matrix().asDiagonal();
  } else {
    Eigen::MatrixXd P0_full = Eigen::MatrixXd::Zero(n_full, n_full);
    P0_full.topLeftCorner(n_dof, n_dof) =
        std::pow(options.initial_velocity_std_m_s, 2) * full.M * full.M.transpose();
    P0_full.bottomRightCorner(n_dof, n_dof) =
        std::pow(options.initial_displacement_std_m, 2) * Eigen::MatrixXd::Identity(n_dof, n_dof);
    em.P0 = em.Wt * P0_full * em.Wt.transpose();
  }
  em.P0 = 0.5 * (em.P0 + em.P0.transpose());
  if (options.unknown_load.kind != EstimationModelOptions::UnknownLoad::Kind::kNone)
    add_unknown_loads(em, full, options, basis, work.A());
  // The first frame's estimate: the prior of z = (x_s, x_t) (EstimationModelOptions::first_frame_estimate).
  if (reduce && options.first_frame_estimate && options.truncated_response && em.truncated_modes() > 0) {
    if (!(options.first_frame_force_std_N > 0.0) || !(options.first_frame_moment_std_Nm >= 0.0))
      throw std::invalid_argument("estimation model: first_frame_force_std_N must be positive and "
                                  "first_frame_moment_std_Nm not negative");
    const int rt = em.truncated_modes(), r = em.n_modes, n = em.n(), nz = n + 2 * rt;
    const double w1 = 2.0 * std::acos(-1.0) * em.mode_frequencies_hz(0);
    Eigen::MatrixXd Pz = Eigen::MatrixXd::Zero(nz, nz);
    // Velocities (and unknown loads): as P0 for the kept modes, the flexibility prior's for the truncated ones.
    Pz.topLeftCorner(n, n) = em.P0;  // the unknown loads' block stays; the kept modes' is replaced
    Pz.topLeftCorner(2 * r, n).setZero();
    Pz.topLeftCorner(n, 2 * r).setZero();
    for (int i = 0; i < r; ++i) {
      const double ratio = em.mode_frequencies_hz(0) / em.mode_frequencies_hz(i);
      Pz(i, i) = std::pow(options.initial_velocity_std_m_s * ratio / em.state_scale(i), 2);
    }
    for (int i = 0; i < rt; ++i)
      Pz(n + i, n + i) = std::pow(options.initial_velocity_std_m_s * w1 / em.truncated.omega_rad_s(i), 2);
    // Displacements: q = K^-1 f, f independent nodal forces and moments; the modal displacements of z are
    // eta_kept = Wt(eta rows, q) q and eta_t = Phi_t^T M q.
    Eigen::VectorXd f_var(n_dof);
    for (int i = 0; i < n_dof; ++i) {
      const bool rotation = static_cast<int>(full.dofs.size()) == n_dof && full.dofs[static_cast<size_t>(i)].component >= 3;
      f_var(i) = std::pow(rotation ? options.first_frame_moment_std_Nm : options.first_frame_force_std_N, 2);
    }
    const Eigen::MatrixXd Kinv = full.K.ldlt().solve(Eigen::MatrixXd::Identity(n_dof, n_dof));
    Eigen::MatrixXd Weta(r + rt, n_dof);
    Weta.topRows(r) = em.Wt.block(r, n_dof, r, n_dof);
    Weta.bottomRows(rt) = em.truncated.V_eta.bottomRows(n_dof).transpose() * full.M;
    const Eigen::MatrixXd G = Weta * Kinv;
    const Eigen::MatrixXd Seta = G * f_var.asDiagonal() * G.transpose();
    std::vector<int> eta_index;
    for (int i = 0; i < r; ++i) eta_index.push_back(r + i);
    for (int i = 0; i < rt; ++i) eta_index.push_back(n + rt + i);
    for (size_t a = 0; a < eta_index.size(); ++a)
      for (size_t b = 0; b < eta_index.size(); ++b)
        Pz(eta_index[a], eta_index[b]) = Seta(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b));
    em.first_frame.P = 0.5 * (Pz + Pz.transpose());
    em.first_frame.C.resize(em.n_sensors(), nz);
    em.first_frame.C << em.C, em.truncated.C_v, em.truncated.C_eta;
  }
  Eigen::LLT<Eigen::MatrixXd> check(em.Qd);
  if (check.info() != Eigen::Success)
    throw std::invalid_argument("estimation model: the process-noise covariance Qd is not positive definite "
                                "(process_noise_N2s too small for the sample period?)");
  return em;
}

}  // namespace hil::estimator
