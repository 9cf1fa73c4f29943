#include "mpc/paper_study.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "model/building.hpp"

namespace hil::mpc {

EnergyAccount account_energy(const hil::model::PhModel& model, double h_s, const Eigen::VectorXd& x0,
                             const Eigen::MatrixXd& u_N, const Eigen::MatrixXd& W) {
  const int N = static_cast<int>(u_N.cols());
  const int n = model.n_dof();
  const auto disc = hil::model::discretise_midpoint(model, h_s);
  std::vector<int> top_ux;
  if (!model.dofs.empty() && !model.nodes.empty()) {
    for (int d : hil::model::dofs_at_top_level(model))
      if (model.dofs[static_cast<size_t>(d)].component == 0) top_ux.push_back(d);
  }
  EnergyAccount acc;
  acc.t_s = Eigen::VectorXd::LinSpaced(N + 1, 0.0, N * h_s);
  acc.hamiltonian_J.resize(N + 1);
  acc.withdrawn_cum_J.resize(N + 1);
  if (!top_ux.empty()) acc.top_displacement_m.resize(N + 1);
  auto top = [&](const Eigen::VectorXd& x) {
    double s = 0.0;
    for (int d : top_ux) s += x[n + d];
    return s / static_cast<double>(top_ux.size());
  };
  Eigen::VectorXd x = x0;
  acc.initial_J = hil::model::hamiltonian(model, x0);
  acc.hamiltonian_J[0] = acc.initial_J;
  acc.withdrawn_cum_J[0] = 0.0;
  if (!top_ux.empty()) acc.top_displacement_m[0] = top(x);
  for (int k = 0; k < N; ++k) {
    const Eigen::VectorXd x1 = disc.step(x, u_N.col(k));
    const auto e = hil::model::midpoint_step_energy(model, h_s, x, x1, u_N.col(k));
    const Eigen::VectorXd xm = 0.5 * (x + x1);
    acc.withdrawn_J -= e.supplied_J;
    acc.dissipated_J += e.dissipated_J;
    if (W.size() > 0) acc.state_cost += h_s * xm.dot(W * xm);
    acc.integral_x2 += h_s * xm.squaredNorm();
    x = x1;
    acc.hamiltonian_J[k + 1] = hil::model::hamiltonian(model, x);
    acc.withdrawn_cum_J[k + 1] = acc.withdrawn_J;
    if (!top_ux.empty()) acc.top_displacement_m[k + 1] = top(x);
  }
  acc.remaining_J = hil::model::hamiltonian(model, x);
  acc.balance_residual_J = acc.initial_J - acc.withdrawn_J - acc.dissipated_J - acc.remaining_J;
  return acc;
}

StateWeight paper_state_weight(const hil::model::PhModel& model, PaperWeight weight) {
  if (weight == PaperWeight::kHamiltonian) return StateWeight::hamiltonian();
  const auto dofs = hil::model::dofs_at_top_level(model);
  if (dofs.empty())
    throw std::invalid_argument("paper_state_weight: model '" + model.name +
                                "' has no node labels, so its top storey is unknown; load it from a building file");
  return StateWeight::dof_subset(dofs);
}

StateWeight top_storey_weight(const hil::model::PhModel& model, const std::string& variant, double scale) {
  std::vector<int> S = hil::model::dofs_at_top_level(model);
  if (S.empty())
    throw std::invalid_argument("top_storey_weight: model '" + model.name +
                                "' has no node labels, so its top storey is unknown; load it from a building file");
  if (!(scale > 0.0) || !std::isfinite(scale))
    throw std::invalid_argument("top_storey_weight: the scale must be positive and finite");
  if (variant == "dof-energy" && scale == 1.0) return StateWeight::dof_subset(S);
  if (variant == "translations") {
    std::vector<int> T;
    for (int d : S)
      if (model.dofs[static_cast<size_t>(d)].component < 3) T.push_back(d);
    S = T;
  }
  const int n = model.n_dof();
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(n, static_cast<int>(S.size()));
  for (size_t i = 0; i < S.size(); ++i) E(S[i], static_cast<int>(i)) = 1.0;
  const Eigen::MatrixXd Minv = model.M.inverse();
  const Eigen::MatrixXd Kss = E.transpose() * model.K * E;
  Eigen::MatrixXd Wp, Wq = E * Kss * E.transpose();
  if (variant == "dof-energy" || variant == "translations") {
    Wp = Minv * E * (E.transpose() * model.M * E) * E.transpose() * Minv;  // qdot_S^T M_SS qdot_S
  } else if (variant == "state-block") {
    Wp = E * (E.transpose() * Minv * E) * E.transpose();  // p_S^T (M^-1)_SS p_S
  } else if (variant == "displacement") {
    Wp = Eigen::MatrixXd::Zero(n, n);
  } else if (variant == "elements") {
    throw std::invalid_argument("top_storey_weight: the 'elements' reading needs the building: use "
                                "top_storey_element_weight(building, model)");
  } else {
    throw std::invalid_argument("top_storey_weight: unknown variant '" + variant +
                                "' (use dof-energy, state-block, translations or displacement)");
  }
  return StateWeight::state_blocks(scale * Wp, scale * Wq);
}

StateWeight top_storey_element_weight(const hil::model::Building& building, const hil::model::PhModel& model,
                                      double scale) {
  if (building.nodes.empty() || model.dofs.empty())
    throw std::invalid_argument("top_storey_element_weight: the building has no nodes or the model no DOF labels");
  // The two highest distinct levels.
  constexpr double kLevelTol_m = 1e-6;
  std::vector<double> z;
  for (const auto& x : building.nodes) z.push_back(x.z());
  std::sort(z.begin(), z.end());
  const double z_top = z.back();
  double z_below = z_top;
  for (auto it = z.rbegin(); it != z.rend(); ++it)
    if (*it < z_top - kLevelTol_m) {
      z_below = *it;
      break;
    }
  const auto top = hil::model::assemble_element_subset(building, model, [&](const hil::model::Element& e) {
    const Eigen::Vector3d& xa = building.nodes[static_cast<std::size_t>(e.node_a)];
    const Eigen::Vector3d& xb = building.nodes[static_cast<std::size_t>(e.node_b)];
    return !(std::min(xa.z(), xb.z()) < z_below - kLevelTol_m);  // both nodes in the top storey
  });
  if (top.elements == 0) throw std::invalid_argument("top_storey_element_weight: no element lies in the top storey");
  const Eigen::MatrixXd Minv = model.M.inverse();
  return StateWeight::state_blocks(scale * Minv * top.M * Minv, scale * top.K);
}

PaperStudy run_paper_study(const hil::model::PhModel& model, PaperWeight weight, const PaperStudyOptions& options) {
  PaperStudy study;
  study.weight_key = weight == PaperWeight::kHamiltonian ? "hamiltonian" : "top-storey";
  study.weight_label = weight == PaperWeight::kHamiltonian ? "W = Q (full Hamiltonian)"
                                                           : "W = Hamiltonian of the upmost storey";
  study.n_steps = options.n_steps;
  study.h_s = options.horizon_s / options.n_steps;
  const StateWeight W = weight == PaperWeight::kHamiltonian ? paper_state_weight(model, weight)
                        : options.top_storey_weight
                            ? *options.top_storey_weight
                            : top_storey_weight(model, options.top_storey_variant, options.top_storey_scale);
  const int m = model.n_inputs();

  {
    StudyCase c;
    c.key = "uncontrolled";
    c.label = "uncontrolled";
    c.u_N = Eigen::MatrixXd::Zero(m, options.n_steps);
    OcpSpec spec{study.h_s, options.n_steps, W, ControlCost::kQuadratic, 1.0};
    ModalOcp ocp(model, spec);
    c.energy = account_energy(model, study.h_s, model.x0, c.u_N, ocp.physical_weight());
    study.cases.push_back(std::move(c));
  }
  auto solve_case = [&](const std::string& key, const std::string& label, ControlCost cost, double mu) {
    OcpSpec spec{study.h_s, options.n_steps, W, cost, mu};
    ModalOcp ocp(model, spec);
    OcpSolver solver(ocp, options.solver);
    const OcpSolution sol = solver.solve(model.x0);
    StudyCase c;
    c.key = key;
    c.label = label;
    c.u_N = sol.u_N;
    c.objective = sol.objective;
    c.solve_s = sol.solve_s;
    c.solve_cpu_s = sol.solve_cpu_s;
    c.iterations = sol.iterations;
    c.hessian_products = sol.hessian_products;
    c.active_bounds = sol.active_bounds;
    c.kkt_residual = sol.kkt_residual;
    c.converged = sol.converged;
    c.energy = account_energy(model, study.h_s, model.x0, c.u_N, ocp.physical_weight());
    study.cases.push_back(std::move(c));
  };
  for (double mu : options.mus) {
    char key[32], label[64];
    std::snprintf(key, sizeof key, "lq_mu_%.0e", mu);
    std::snprintf(label, sizeof label, "quadratic cost, mu = %.0e", mu);
    std::string k(key);
    // "1e-06" -> "1e-6"
    for (size_t p = k.find("e-0"); p != std::string::npos; p = k.find("e-0")) k.erase(p + 2, 1);
    std::string l(label);
    for (size_t p = l.find("e-0"); p != std::string::npos; p = l.find("e-0")) l.erase(p + 2, 1);
    solve_case(k, l, ControlCost::kQuadratic, mu);
  }
  solve_case("ph", "pH cost (supplied energy)", ControlCost::kSuppliedEnergy, 0.0);
  return study;
}

std::vector<PaperRow> paper_reference_rows(PaperWeight weight) {
  if (weight == PaperWeight::kHamiltonian)
    return {{"uncontrolled", 0.0, 13895.0, 1e-1, 13906.0},
            {"lq_mu_1e-6", 2705.0, 11194.0, 1e-2, 13906.0},
            {"lq_mu_1e-8", 8221.0, 5712.0, 1e-5, 13906.0},
            {"ph", 9019.0, 4882.0, 1e-5, 13906.0}};
  return {{"uncontrolled", 0.0, 13895.0, 1e-1, 13906.0},
          {"lq_mu_1e-6", 4174.0, 9812.0, 1e-4, 13906.0},
          {"lq_mu_1e-8", 855.0, 13295.0, 1e-4, 13906.0},
          {"ph", 4359.0, 9646.0, 1e-2, 13906.0}};
}

namespace {

const PaperRow* find_row(const std::vector<PaperRow>& rows, const std::string& key) {
  for (const auto& r : rows)
    if (key == r.key) return &r;
  return nullptr;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string deviation(double ours, double paper) {
  if (paper == 0.0) return ours == 0.0 ? "0 %" : "n/a";
  return fmt("%+.1f %%", 100.0 * (ours - paper) / paper);
}

}  // namespace

std::string study_markdown(const PaperStudy& study, PaperWeight weight) {
  const auto rows = paper_reference_rows(weight);
  std::ostringstream os;
  os << "### " << study.weight_label << "\n\n"
     << "T = " << fmt("%g", study.h_s * study.n_steps) << " s, N = " << study.n_steps
     << " midpoint steps (" << study.n_steps + 1 << " grid points). Ours | paper | relative deviation.\n\n"
     << "| case | withdrawn J | paper | dev | dissipated J | paper | dev | remaining H(T) J | paper | initial J | paper "
        "| balance residual J | solve s (wall / CPU) | iterations (sweeps) |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : study.cases) {
    const PaperRow* r = find_row(rows, c.key);
    const auto& e = c.energy;
    os << "| " << c.label << " | " << fmt("%.0f", e.withdrawn_J) << " | " << (r ? fmt("%.0f", r->withdrawn_J) : "")
       << " | " << (r ? deviation(e.withdrawn_J, r->withdrawn_J) : "") << " | " << fmt("%.0f", e.dissipated_J) << " | "
       << (r ? fmt("%.0f", r->dissipated_J) : "") << " | " << (r ? deviation(e.dissipated_J, r->dissipated_J) : "")
       << " | " << fmt("%.1e", e.remaining_J) << " | " << (r ? fmt("%.0e", r->remaining_J) : "") << " | "
       << fmt("%.0f", e.initial_J) << " | " << (r ? fmt("%.0f", r->initial_J) : "") << " | "
       << fmt("%.1e", e.balance_residual_J) << " | " << fmt("%.2f", c.solve_s) << " / " << fmt("%.2f", c.solve_cpu_s)
       << " | " << c.iterations << " (" << c.hessian_products << ") |\n";
  }
  return os.str();
}

std::string study_csv(const PaperStudy& study, PaperWeight weight) {
  const auto rows = paper_reference_rows(weight);
  std::ostringstream os;
  os << "weight,case,withdrawn_J,dissipated_J,remaining_J,initial_J,balance_residual_J,objective,solve_s,iterations,"
        "hessian_products,active_bounds,kkt_residual,paper_withdrawn_J,paper_dissipated_J,paper_remaining_J,"
        "paper_initial_J,withdrawn_rel_dev,dissipated_rel_dev\n";
  os.precision(10);
  for (const auto& c : study.cases) {
    const PaperRow* r = find_row(rows, c.key);
    const auto& e = c.energy;
    os << study.weight_key << "," << c.key << "," << e.withdrawn_J << "," << e.dissipated_J << "," << e.remaining_J
       << "," << e.initial_J << "," << e.balance_residual_J << "," << c.objective << "," << c.solve_s << ","
       << c.iterations << "," << c.hessian_products << "," << c.active_bounds << "," << c.kkt_residual << ",";
    if (r) {
      os << r->withdrawn_J << "," << r->dissipated_J << "," << r->remaining_J << "," << r->initial_J << ","
         << (r->withdrawn_J != 0.0 ? (e.withdrawn_J - r->withdrawn_J) / r->withdrawn_J : 0.0) << ","
         << (e.dissipated_J - r->dissipated_J) / r->dissipated_J;
    } else {
      os << ",,,,,";
    }
    os << "\n";
  }
  return os.str();
}

std::vector<TurnpikeRow> run_turnpike_study(const hil::model::PhModel& model, const std::vector<double>& horizons_s,
                                            double h_s, const OcpSolverOptions& options) {
  std::vector<TurnpikeRow> rows;
  Eigen::MatrixXd previous;
  for (double T : horizons_s) {
    TurnpikeRow r;
    r.horizon_s = T;
    r.n_steps = static_cast<int>(std::lround(T / h_s));
    OcpSpec spec{h_s, r.n_steps, StateWeight::hamiltonian(), ControlCost::kSuppliedEnergy, 0.0};
    ModalOcp ocp(model, spec);
    OcpSolver solver(ocp, options);
    // Warm start: the shorter horizon's inputs, then zeros.
    Eigen::MatrixXd start = Eigen::MatrixXd::Zero(model.n_inputs(), r.n_steps);
    if (previous.cols() > 0 && previous.cols() <= r.n_steps) start.leftCols(previous.cols()) = previous;
    const auto sol = solver.solve(model.x0, start);
    previous = sol.v;
    const auto e = account_energy(model, h_s, model.x0, sol.u_N, ocp.physical_weight());
    r.integral_x2 = e.integral_x2;
    r.integral_w = e.state_cost;
    r.withdrawn_J = e.withdrawn_J;
    r.solve_s = sol.solve_s;
    r.iterations = sol.iterations;
    r.converged = sol.converged;
    r.t_s = e.t_s;
    // |x_k|^2 along the grid
    const auto disc = hil::model::discretise_midpoint(model, h_s);
    r.x2.resize(r.n_steps + 1);
    Eigen::VectorXd x = model.x0;
    r.x2[0] = x.squaredNorm();
    for (int k = 0; k < r.n_steps; ++k) {
      x = disc.step(x, sol.u_N.col(k));
      r.x2[k + 1] = x.squaredNorm();
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

std::string turnpike_markdown(const std::vector<TurnpikeRow>& rows) {
  std::ostringstream os;
  os << "| T s | N | int_0^T abs(x)^2 dt | int_0^T x^T Q x dt (J s) | withdrawn J | solve s | iterations | converged |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows)
    os << "| " << fmt("%g", r.horizon_s) << " | " << r.n_steps << " | " << fmt("%.6e", r.integral_x2) << " | "
       << fmt("%.3f", r.integral_w) << " | " << fmt("%.1f", r.withdrawn_J) << " | " << fmt("%.3f", r.solve_s) << " | "
       << r.iterations << " | " << (r.converged ? "yes" : "no") << " |\n";
  return os.str();
}

}  // namespace hil::mpc
