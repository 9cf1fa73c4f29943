// bench_ocp: the paper's full OCP (N = 300, 28 inputs, 304 states, pH cost, W = Q) with the fast solver
// and with Ipopt (median of each, ratio Ipopt / fast), and the warm-started receding-horizon step of the
// MPC (horizon 0.5 s at 100 Hz: N = 50, h = 0.01 s; previous solution shifted by one step) on the full
// model along a closed-loop run. The last line is one JSON object.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "mpc/ipopt_reference.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}
double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_ocp: fast OCP solver vs Ipopt, and the warm-started MPC step"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  int reps = 5, ipopt_reps = 1, mpc_steps = 100;
  bool skip_ipopt = false;
  std::string weight = "hamiltonian";
  app.add_option("--building", building)->capture_default_str();
  app.add_option("--reps", reps, "fast-solver repetitions")->capture_default_str();
  app.add_option("--ipopt-reps", ipopt_reps, "Ipopt repetitions")->capture_default_str();
  app.add_option("--mpc-steps", mpc_steps, "receding-horizon steps")->capture_default_str();
  app.add_option("--weight", weight, "hamiltonian or top-storey")->check(CLI::IsMember({"hamiltonian", "top-storey"}));
  app.add_flag("--skip-ipopt", skip_ipopt);
  hil::mpc::OcpSolverOptions opts;
  bool verbose = false;
  app.add_option("--kkt-tol", opts.kkt_tol_rel)->capture_default_str();
  app.add_option("--gp-steps", opts.max_gp_steps)->capture_default_str();
  app.add_option("--cg-forcing", opts.cg_forcing_max)->capture_default_str();
  app.add_option("--cg-steps", opts.max_cg_steps)->capture_default_str();
  app.add_option("--cg-margin", opts.cg_kkt_margin)->capture_default_str();
  app.add_flag("--verbose", verbose);
  double ipopt_max_cpu_s = 3600.0;
  int ipopt_print = 0;
  app.add_option("--ipopt-max-cpu-s", ipopt_max_cpu_s, "Ipopt's CPU-time limit")->capture_default_str();
  app.add_option("--ipopt-print-level", ipopt_print)->capture_default_str();
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  const auto model = hil::model::load_model(building);
  const hil::mpc::StateWeight W = weight == "hamiltonian" ? hil::mpc::StateWeight::hamiltonian()
                                                          : hil::mpc::StateWeight::dof_subset(hil::model::dofs_at_top_level(model));
  const hil::mpc::OcpSpec spec{1.0 / 300.0, 300, W, hil::mpc::ControlCost::kSuppliedEnergy, 0.0};

  auto t0 = std::chrono::steady_clock::now();
  hil::mpc::ModalOcp ocp(model, spec);
  const double prepare_s = seconds_since(t0);
  hil::mpc::OcpSolver solver(ocp, opts);

  // Cost of one Hessian-vector product (forward + adjoint sweep).
  Eigen::MatrixXd s = Eigen::MatrixXd::Random(ocp.n_inputs(), ocp.n_steps()), hs;
  t0 = std::chrono::steady_clock::now();
  const int n_hv = 50;
  for (int i = 0; i < n_hv; ++i) ocp.hessian_times(s, &hs);
  const double hv_ms = 1e3 * seconds_since(t0) / n_hv;

  std::vector<double> fast, fast_cpu;
  hil::mpc::OcpSolution sol;
  for (int r = 0; r < reps; ++r) {
    sol = solver.solve(model.x0);
    fast.push_back(sol.solve_s);
    fast_cpu.push_back(sol.solve_cpu_s);
  }
  std::cerr << "fast: J = " << sol.objective << ", " << sol.iterations << " iterations, " << sol.cg_steps << " CG steps, "
            << sol.hessian_products << " sweeps, " << sol.active_bounds << " active bounds, KKT " << sol.kkt_residual
            << " <= " << sol.kkt_tolerance << ", median " << median(fast) << " s, sweep " << hv_ms << " ms\n";

  std::vector<double> ipopt;
  double obj_rel = -1.0, u_dev = -1.0;
  int ipopt_iterations = 0;
  if (!skip_ipopt) {
    for (int r = 0; r < ipopt_reps; ++r) {
      hil::mpc::IpoptOptions io;
      io.max_cpu_s = ipopt_max_cpu_s;
      io.print_level = ipopt_print;
      const auto ip = hil::mpc::solve_with_ipopt(model, spec, model.x0, io);
      ipopt.push_back(ip.solve_s);
      ipopt_iterations = ip.iterations;
      obj_rel = std::abs(ip.objective - sol.objective) / std::max(std::abs(ip.objective), 1.0);
      u_dev = (ip.v - sol.v).cwiseAbs().maxCoeff();
      std::cerr << "ipopt: " << ip.status << ", J = " << ip.objective << ", " << ip.iterations << " iterations, "
                << ip.solve_s << " s; |dJ|/|J| = " << obj_rel << ", max |du|/u_max = " << u_dev << "\n";
    }
  }

  // Receding horizon on the full model: 0.5 s at 100 Hz.
  const hil::mpc::OcpSpec mpc_spec{0.01, 50, W, hil::mpc::ControlCost::kSuppliedEnergy, 0.0};
  hil::mpc::ModalOcp mpc_ocp(model, mpc_spec);
  hil::mpc::OcpSolver mpc_solver(mpc_ocp, opts);
  const auto plant = hil::model::discretise_midpoint(model, mpc_spec.h_s);
  Eigen::VectorXd x = model.x0;
  auto mpc_sol = mpc_solver.solve(x);
  const double cold_ms = 1e3 * mpc_sol.solve_s;
  std::cerr << "mpc cold step: " << cold_ms << " ms, active-set iterations " << mpc_sol.active_set_iterations
            << ", GPCG iterations " << mpc_sol.iterations - mpc_sol.active_set_iterations << ", sweeps "
            << mpc_sol.hessian_products << ", active bounds " << mpc_sol.active_bounds << ", explicit form prepared in "
            << mpc_ocp.explicit_prepare_s() << " s\n";
  std::vector<double> warm_ms, warm_cpu_ms;
  std::vector<double> warm_iters;
  int not_converged = 0;
  const double H0 = hil::model::hamiltonian(model, x);
  for (int k = 0; k < mpc_steps; ++k) {
    x = plant.step(x, mpc_sol.u_N.col(0));
    mpc_sol = mpc_solver.solve(x, hil::mpc::shift_inputs(mpc_sol.v));
    warm_ms.push_back(1e3 * mpc_sol.solve_s);
    warm_cpu_ms.push_back(1e3 * mpc_sol.solve_cpu_s);
    warm_iters.push_back(mpc_sol.hessian_products);
    not_converged += !mpc_sol.converged;
    if (verbose)
      std::cerr << "  step " << k << ": " << warm_ms.back() << " ms, it " << mpc_sol.iterations << " (active set "
                << mpc_sol.active_set_iterations << "), cg " << mpc_sol.cg_steps
                << ", sweeps " << mpc_sol.hessian_products << ", active " << mpc_sol.active_bounds << ", kkt "
                << mpc_sol.kkt_residual << "/" << mpc_sol.kkt_tolerance << "\n";
  }
  const double H_end = hil::model::hamiltonian(model, x);
  // The same closed loop with GPCG only (no explicit form: the solver before it), for the ratio.
  std::vector<double> gpcg_ms;
  {
    hil::mpc::OcpSolverOptions o = opts;
    o.use_explicit_form = false;
    hil::mpc::OcpSolver gpcg(mpc_ocp, o);
    Eigen::VectorXd xg = model.x0;
    auto sg = gpcg.solve(xg);
    for (int k = 0; k < mpc_steps; ++k) {
      xg = plant.step(xg, sg.u_N.col(0));
      sg = gpcg.solve(xg, hil::mpc::shift_inputs(sg.v));
      gpcg_ms.push_back(1e3 * sg.solve_s);
    }
    std::cerr << "mpc, GPCG only: warm median " << median(gpcg_ms) << " ms (p90 " << quantile(gpcg_ms, 0.9) << "); H -> "
              << hil::model::hamiltonian(model, xg) << " J\n";
  }
  std::cerr << "mpc: cold " << cold_ms << " ms, warm median " << median(warm_ms) << " ms (p90 " << quantile(warm_ms, 0.9)
            << ", max " << *std::max_element(warm_ms.begin(), warm_ms.end()) << "), median sweeps " << median(warm_iters)
            << ", not converged " << not_converged << "; H " << H0 << " -> " << H_end << " J after " << mpc_steps * 0.01
            << " s\n";

  const double fast_s = median(fast), ipopt_s = median(ipopt);
  // The figures to the decimals (or, %.3e, the 4 significant digits) printf gave them before (idl/json.hpp).
  using hil::json::rounded;
  using hil::json::significant;
  hil::Json j;
  j["fast_s"] = rounded(fast_s, 6);
  j["ipopt_s"] = rounded(ipopt_s, 6);
  j["ratio"] = rounded(ipopt.empty() ? 0.0 : ipopt_s / fast_s, 3);
  j["warm_step_median_ms"] = rounded(median(warm_ms), 4);
  j["warm_step_p90_ms"] = rounded(quantile(warm_ms, 0.9), 4);
  j["warm_step_max_ms"] = rounded(*std::max_element(warm_ms.begin(), warm_ms.end()), 4);
  j["cold_step_ms"] = rounded(cold_ms, 4);
  j["prepare_s"] = rounded(prepare_s, 4);
  j["sweep_ms"] = rounded(hv_ms, 4);
  j["fast_iterations"] = sol.iterations;
  j["fast_sweeps"] = sol.hessian_products;
  j["fast_active_bounds"] = sol.active_bounds;
  j["ipopt_iterations"] = ipopt_iterations;
  j["objective_rel_diff"] = significant(obj_rel, 4);
  j["input_max_diff_rel_umax"] = significant(u_dev, 4);
  j["mpc_not_converged"] = not_converged;
  j["weight"] = weight;
  j["fast_cpu_s"] = rounded(median(fast_cpu), 6);
  j["warm_step_cpu_median_ms"] = rounded(median(warm_cpu_ms), 4);
  j["ipopt_skipped"] = ipopt.empty();
  j["warm_step_gpcg_median_ms"] = rounded(median(gpcg_ms), 4);
  j["mpc_explicit_prepare_s"] = rounded(mpc_ocp.explicit_prepare_s(), 4);
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
