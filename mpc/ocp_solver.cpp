#include "mpc/ocp_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <vector>

namespace hil::mpc {

namespace {

constexpr double kLower = -1.0, kUpper = 1.0;

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
// Sufficient-decrease constant of the projected searches and the backtracking factor.
constexpr double kArmijo = 1e-4;
constexpr double kBacktrack = 0.5;
constexpr int kMaxBacktracks = 30;
// A GP phase ends when a step decreases q by less than this fraction of the best GP decrease so far.
constexpr double kGpStallFraction = 0.25;

using Vec = Eigen::VectorXd;
using Map = Eigen::Map<Vec>;
using CMap = Eigen::Map<const Vec>;

bool binding(double v, double g) { return (v <= kLower && g > 0.0) || (v >= kUpper && g < 0.0); }

Vec project(const Vec& v) { return v.cwiseMax(kLower).cwiseMin(kUpper); }

// Primal-dual active-set iterations on the explicit form (see ocp_solver.hpp). bound[i] in {-1, 0, +1}:
// the bound variable i is fixed at, 0 = free. On return v is the last iterate (not projected) and the
// return value the number of iterations.
// pinned[i]: variable i is held at 0 (a fixed input) and never released.
int active_set_iterations(const ModalOcp& ocp, const Eigen::VectorXd& x0, const Eigen::VectorXd& force0_N,
                          const Eigen::VectorXd& previous_N, const Eigen::VectorXd& load_N, const Vec& v_unc, std::vector<signed char>& bound,
                          const std::vector<char>& pinned, int max_iterations, Vec& v) {
  const Eigen::Index nv = v_unc.size();
  const Eigen::MatrixXd& Hinv = ocp.explicit_hessian_inverse();
  Vec g(nv), g0;
  std::vector<Eigen::Index> A, F;
  A.reserve(static_cast<size_t>(nv));
  F.reserve(static_cast<size_t>(nv));
  Eigen::MatrixXd S, HinvA;
  Eigen::VectorXd rhs, lambda;
  int it = 0;
  while (it < max_iterations) {
    ++it;
    A.clear();
    F.clear();
    for (Eigen::Index i = 0; i < nv; ++i)
      (bound[static_cast<size_t>(i)] != 0 || pinned[static_cast<size_t>(i)] ? A : F).push_back(i);
    const Eigen::Index na = static_cast<Eigen::Index>(A.size()), nf = static_cast<Eigen::Index>(F.size());
    g.setZero();
    if (na == 0) {
      v = v_unc;
    } else if (na <= nf) {
      // Schur complement on H^-1: v = v_unc + H^-1_{:,A} lambda, v_A = bounds; the gradient on A is lambda.
      S.resize(na, na);
      HinvA.resize(nv, na);
      rhs.resize(na);
      for (Eigen::Index b = 0; b < na; ++b) {
        HinvA.col(b) = Hinv.col(A[static_cast<size_t>(b)]);
        rhs[b] = bound[static_cast<size_t>(A[static_cast<size_t>(b)])] - v_unc[A[static_cast<size_t>(b)]];
      }
      for (Eigen::Index b = 0; b < na; ++b)
        for (Eigen::Index a = 0; a < na; ++a) S(a, b) = HinvA(A[static_cast<size_t>(a)], b);
      Eigen::LLT<Eigen::MatrixXd> llt(S);
      if (llt.info() != Eigen::Success) break;
      lambda = llt.solve(rhs);
      v = v_unc;
      v.noalias() += HinvA * lambda;
      for (Eigen::Index a = 0; a < na; ++a) {
        v[A[static_cast<size_t>(a)]] = bound[static_cast<size_t>(A[static_cast<size_t>(a)])];
        g[A[static_cast<size_t>(a)]] = lambda[a];
      }
    } else {
      // Mostly active: minimise over the free variables with a Cholesky of H_FF.
      const Eigen::MatrixXd& H = ocp.explicit_hessian();
      if (g0.size() == 0) ocp.gradient_at_zero(x0, &g0, force0_N, previous_N, load_N);
      Vec vb = Vec::Zero(nv);
      for (Eigen::Index a : A) vb[a] = bound[static_cast<size_t>(a)];
      const Vec gb = H * vb + g0;  // gradient at the bound values with the free variables at 0
      S.resize(nf, nf);
      rhs.resize(nf);
      for (Eigen::Index b = 0; b < nf; ++b) {
        for (Eigen::Index a = 0; a < nf; ++a) S(a, b) = H(F[static_cast<size_t>(a)], F[static_cast<size_t>(b)]);
        rhs[b] = -gb[F[static_cast<size_t>(b)]];
      }
      Eigen::LLT<Eigen::MatrixXd> llt(S);
      if (llt.info() != Eigen::Success) break;
      lambda = llt.solve(rhs);  // the free values
      v = vb;
      for (Eigen::Index b = 0; b < nf; ++b) v[F[static_cast<size_t>(b)]] = lambda[b];
      for (Eigen::Index a : A) {
        double ga = gb[a];
        for (Eigen::Index b = 0; b < nf; ++b) ga += H(a, F[static_cast<size_t>(b)]) * lambda[b];
        g[a] = ga;
      }
    }
    // Release bounds with a multiplier of the wrong sign, fix free variables outside the box.
    bool changed = false;
    for (Eigen::Index i = 0; i < nv; ++i) {
      if (pinned[static_cast<size_t>(i)]) continue;
      signed char& bi = bound[static_cast<size_t>(i)];
      signed char nb = bi;
      if (bi != 0) {
        if (!(bi * g[i] < 0.0)) nb = 0;
      } else if (v[i] > kUpper) {
        nb = 1;
      } else if (v[i] < kLower) {
        nb = -1;
      }
      changed |= (nb != bi);
      bi = nb;
    }
    if (!changed) break;
  }
  return it;
}

}  // namespace

Eigen::MatrixXd shift_inputs(const Eigen::MatrixXd& v) {
  Eigen::MatrixXd s(v.rows(), v.cols());
  if (v.cols() == 0) return s;
  s.leftCols(v.cols() - 1) = v.rightCols(v.cols() - 1);
  s.col(v.cols() - 1) = v.col(v.cols() - 1);
  return s;
}

OcpSolver::OcpSolver(const ModalOcp& ocp, OcpSolverOptions options) : ocp_(ocp), options_(options) {}

OcpSolution OcpSolver::solve(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v_start,
                             const std::vector<bool>& fixed_inputs, const Eigen::VectorXd& force0_N,
                             const Eigen::VectorXd& previous_N, const Eigen::VectorXd& load_N) const {
  const auto t_start = std::chrono::steady_clock::now();
  const double cpu_start = thread_cpu_s();
  const int m = ocp_.n_inputs(), N = ocp_.n_steps();
  const Eigen::Index nv = static_cast<Eigen::Index>(m) * N;
  OcpSolution sol;

  Eigen::MatrixXd Vm = (v_start.size() == 0) ? Eigen::MatrixXd::Zero(m, N) : v_start;
  if (Vm.rows() != m || Vm.cols() != N)
    throw std::invalid_argument("OcpSolver: warm start must be " + std::to_string(m) + " x " + std::to_string(N));
  if (!fixed_inputs.empty() && fixed_inputs.size() != static_cast<size_t>(m))
    throw std::invalid_argument("OcpSolver: fixed_inputs has " + std::to_string(fixed_inputs.size()) +
                                " flags, expected none or " + std::to_string(m));
  std::vector<char> pinned(static_cast<size_t>(nv), 0);
  for (size_t i = 0; i < fixed_inputs.size(); ++i)
    if (fixed_inputs[i])
      for (int k = 0; k < N; ++k) pinned[static_cast<size_t>(k) * static_cast<size_t>(m) + i] = 1;
  // A variable that may not move: a fixed input, or at a bound with the gradient pointing out of the box.
  auto held = [&](Eigen::Index i, double vi, double gi) { return pinned[static_cast<size_t>(i)] || binding(vi, gi); };
  auto kkt_norm = [&](const Vec& vv, const Vec& gg) {
    double r = 0.0;
    for (Eigen::Index i = 0; i < nv; ++i)
      if (!held(i, vv[i], gg[i])) r = std::max(r, std::abs(gg[i]));
    return r;
  };
  Vec v = project(CMap(Vm.data(), nv));
  for (Eigen::Index i = 0; i < nv; ++i)
    if (pinned[static_cast<size_t>(i)]) v[i] = 0.0;
  if (options_.use_explicit_form && ocp_.has_explicit_form() && options_.max_iterations > 0) {
    if (x0.size() != 2 * ocp_.n_modes())
      throw std::invalid_argument("OcpSolver: x0 has " + std::to_string(x0.size()) + " entries, expected " +
                                  std::to_string(2 * ocp_.n_modes()));
    Vec v_unc;
    ocp_.unconstrained_minimiser(x0, &v_unc, force0_N, previous_N, load_N);
    std::vector<signed char> bound(static_cast<size_t>(nv), 0);
    const bool cold = v_start.size() == 0;
    for (Eigen::Index i = 0; i < nv; ++i) {
      const double vi = cold ? v_unc[i] : v[i];
      bound[static_cast<size_t>(i)] =
          pinned[static_cast<size_t>(i)] ? 0 : (vi >= kUpper ? 1 : (vi <= kLower ? -1 : 0));
    }
    Vec v_as = v;
    sol.active_set_iterations = active_set_iterations(
        ocp_, x0, force0_N, previous_N, load_N, v_unc, bound, pinned, std::min(options_.max_active_set_iterations, options_.max_iterations), v_as);
    if (v_as.allFinite()) v = project(v_as);
  }
  Eigen::MatrixXd Gm(m, N), Sm(m, N), HSm(m, N);
  auto hess = [&](const Vec& s, Vec& hs) {
    Sm = Eigen::Map<const Eigen::MatrixXd>(s.data(), m, N);
    ocp_.hessian_times(Sm, &HSm);
    hs = Map(HSm.data(), nv);
    ++sol.hessian_products;
  };

  Vm = Eigen::Map<const Eigen::MatrixXd>(v.data(), m, N);
  double q = ocp_.objective(x0, Vm, &Gm, force0_N, previous_N, load_N);
  ++sol.hessian_products;
  Vec g = Map(Gm.data(), nv);

  const double scale = std::max({ocp_.energy(x0), std::abs(q), 1.0});
  sol.kkt_tolerance = options_.kkt_tol_rel * scale;

  Vec d(nv), Hd(nv), s(nv), Hs(nv), r(nv), z(nv), p(nv), Hp(nv), dx(nv), Hdx(nv);
  std::vector<char> free_mask(static_cast<size_t>(nv));
  std::vector<Eigen::LLT<Eigen::MatrixXd>> blocks(static_cast<size_t>(N));
  std::vector<std::vector<int>> block_index(static_cast<size_t>(N));
  double r_first = -1.0;
  bool moved = false;  // v changed after the first sweep

  for (sol.iterations = sol.active_set_iterations; sol.iterations < options_.max_iterations; ++sol.iterations) {
    const double kkt = kkt_norm(v, g);
    sol.kkt_residual = kkt;
    if (kkt <= sol.kkt_tolerance) {
      sol.converged = true;
      break;
    }

    // Gradient projection phase.
    double best_decrease = 0.0;
    for (int gp = 0; gp < options_.max_gp_steps; ++gp) {
      for (Eigen::Index i = 0; i < nv; ++i) d[i] = held(i, v[i], g[i]) ? 0.0 : -g[i];
      const double dd = d.squaredNorm();
      if (dd == 0.0) break;
      hess(d, Hd);
      const double dHd = d.dot(Hd);
      double alpha = dHd > 0.0 ? dd / dHd : 1.0;
      bool accepted = false;
      double q_new = q;
      for (int bt = 0; bt < kMaxBacktracks; ++bt) {
        s = project(v + alpha * d) - v;
        const bool clipped = (s - alpha * d).cwiseAbs().maxCoeff() > 0.0;
        if (clipped) {
          hess(s, Hs);
        } else {
          Hs = alpha * Hd;
        }
        const double gs = g.dot(s);
        q_new = q + gs + 0.5 * s.dot(Hs);
        if (q_new <= q + kArmijo * gs) {
          accepted = true;
          break;
        }
        alpha *= kBacktrack;
      }
      if (!accepted) break;
      int changed = 0;
      for (Eigen::Index i = 0; i < nv; ++i) {
        const double vn = v[i] + s[i];
        const bool was = v[i] <= kLower || v[i] >= kUpper;
        const bool now = vn <= kLower || vn >= kUpper;
        changed += (was != now);
      }
      v += s;
      v = project(v);
      g += Hs;
      moved = true;
      const double decrease = q - q_new;
      q = q_new;
      best_decrease = std::max(best_decrease, decrease);
      if (changed == 0 || decrease <= kGpStallFraction * best_decrease) break;
    }

    // CG phase on the non-binding variables.
    int n_free = 0;
    for (Eigen::Index i = 0; i < nv; ++i) {
      free_mask[static_cast<size_t>(i)] = !held(i, v[i], g[i]);
      n_free += free_mask[static_cast<size_t>(i)];
    }
    if (n_free == 0) continue;
    for (int k = 0; k < N; ++k) {
      auto& idx = block_index[static_cast<size_t>(k)];
      idx.clear();
      for (int i = 0; i < m; ++i)
        if (free_mask[static_cast<size_t>(k * m + i)]) idx.push_back(i);
      if (idx.empty()) continue;
      const Eigen::MatrixXd& Hk = ocp_.hessian_block(k);
      const int f = static_cast<int>(idx.size());
      Eigen::MatrixXd sub(f, f);
      for (int a = 0; a < f; ++a)
        for (int b = 0; b < f; ++b) sub(a, b) = Hk(idx[a], idx[b]);
      const double ridge = 1e-12 * std::max(sub.diagonal().maxCoeff(), 1e-300);
      sub.diagonal().array() += ridge;
      blocks[static_cast<size_t>(k)].compute(sub);
    }
    auto precondition = [&](const Vec& res, Vec& out) {
      out.setZero();
      Eigen::VectorXd rk, zk;
      for (int k = 0; k < N; ++k) {
        const auto& idx = block_index[static_cast<size_t>(k)];
        if (idx.empty()) continue;
        const int f = static_cast<int>(idx.size());
        rk.resize(f);
        for (int a = 0; a < f; ++a) rk[a] = res[k * m + idx[a]];
        zk = blocks[static_cast<size_t>(k)].solve(rk);
        for (int a = 0; a < f; ++a) out[k * m + idx[a]] = zk[a];
      }
    };

    for (Eigen::Index i = 0; i < nv; ++i) r[i] = free_mask[static_cast<size_t>(i)] ? -g[i] : 0.0;
    const double gF = r.norm();
    if (r_first < 0.0) r_first = gF;
    const double eta = std::min(options_.cg_forcing_max, gF / std::max(r_first, 1e-300));
    const double cg_target = eta * gF;
    // CG also stops once the free gradient meets the KKT test itself (infinity norm, with a margin).
    const double cg_target_inf = options_.cg_kkt_margin * sol.kkt_tolerance;
    dx.setZero();
    Hdx.setZero();
    precondition(r, z);
    p = z;
    double rz = r.dot(z);
    for (int it = 0; it < options_.max_cg_steps; ++it) {
      hess(p, Hp);
      for (Eigen::Index i = 0; i < nv; ++i)
        if (!free_mask[static_cast<size_t>(i)]) Hp[i] = 0.0;
      const double pHp = p.dot(Hp);
      ++sol.cg_steps;
      if (!(pHp > 0.0)) break;
      const double alpha = rz / pHp;
      dx += alpha * p;
      // Hdx must be the full product (also on fixed rows) for the gradient update: recompute below.
      r -= alpha * Hp;
      if (r.norm() <= cg_target || r.cwiseAbs().maxCoeff() <= cg_target_inf) break;
      precondition(r, z);
      const double rz_new = r.dot(z);
      p = z + (rz_new / rz) * p;
      rz = rz_new;
    }
    if (dx.squaredNorm() == 0.0) continue;

    // Projected search along P(v + alpha dx).
    double alpha = 1.0;
    bool full_computed = false;
    for (int bt = 0; bt < kMaxBacktracks; ++bt) {
      s = project(v + alpha * dx) - v;
      const bool clipped = (s - alpha * dx).cwiseAbs().maxCoeff() > 0.0;
      if (clipped || !full_computed) {
        if (!clipped) {
          hess(dx, Hdx);
          full_computed = true;
          Hs = alpha * Hdx;
        } else {
          hess(s, Hs);
        }
      } else {
        Hs = alpha * Hdx;
      }
      const double gs = g.dot(s);
      const double q_new = q + gs + 0.5 * s.dot(Hs);
      if (q_new <= q + kArmijo * gs) {
        v = project(v + s);
        g += Hs;
        q = q_new;
        moved = true;
        break;
      }
      alpha *= kBacktrack;
    }
  }

  // Final objective and gradient from a fresh sweep (removes the drift of the incremental updates); not
  // needed when GPCG did not move (the first sweep was at this v).
  Vm = Eigen::Map<const Eigen::MatrixXd>(v.data(), m, N);
  if (moved) {
    sol.objective = ocp_.objective(x0, Vm, &Gm, force0_N, previous_N, load_N);
    ++sol.hessian_products;
    g = Map(Gm.data(), nv);
  } else {
    sol.objective = q;
  }
  sol.kkt_residual = kkt_norm(v, g);
  sol.converged = sol.kkt_residual <= sol.kkt_tolerance;
  sol.status = sol.converged ? "converged"
                             : "not converged: KKT residual " + std::to_string(sol.kkt_residual) + " J > " +
                                   std::to_string(sol.kkt_tolerance) + " J after " +
                                   std::to_string(sol.iterations) + " iterations";
  sol.v = Vm;
  sol.u_N = ocp_.u_max().asDiagonal() * Vm;
  sol.active_bounds = static_cast<int>((v.array().abs() >= kUpper).count());
  sol.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  sol.solve_cpu_s = thread_cpu_s() - cpu_start;
  return sol;
}

}  // namespace hil::mpc
