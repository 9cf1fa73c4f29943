#include "mpc/ipopt_reference.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <Eigen/Sparse>
#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

namespace hil::mpc {

namespace {

using Sparse = Eigen::SparseMatrix<double, Eigen::ColMajor>;
using Ipopt::Index;
using Ipopt::Number;

Sparse sparse(const Eigen::MatrixXd& A) { return A.sparseView(0.0, 0.0); }

struct Triplet {
  Index row, col;
  double value;
};

// The sparse OCP with states (see the header). Variable layout: block k = 1..N holds (v_k, q_k) at
// (k - 1) 2n; the scaled inputs of step k at 2 n N + k m.
class SparseOcpNlp final : public Ipopt::TNLP {
 public:
  SparseOcpNlp(const hil::model::PhModel& model, const OcpSpec& spec, const Eigen::VectorXd& x0)
      : n_(model.n_dof()), m_(model.n_inputs()), N_(spec.n_steps), h_(spec.h_s), spec_(spec), model_(model) {
    const Eigen::MatrixXd& M = model.M;
    v0_ = model.Q.topLeftCorner(n_, n_) * x0.head(n_);  // qdot = M^-1 p
    q0_ = x0.tail(n_);
    H0_ = hil::model::hamiltonian(model, x0);
    // State weight blocks in (v, q).
    Eigen::MatrixXd Wv = Eigen::MatrixXd::Zero(n_, n_), Wq = Eigen::MatrixXd::Zero(n_, n_);
    if (spec.weight.kind == StateWeight::Kind::kHamiltonian) {
      Wv = M;
      Wq = model.K;
    } else if (spec.weight.kind == StateWeight::Kind::kDofSubset) {
      for (int a : spec.weight.dofs)
        for (int b : spec.weight.dofs) {
          Wv(a, b) = M(a, b);
          Wq(a, b) = model.K(a, b);
        }
    } else if (spec.weight.kind == StateWeight::Kind::kStateBlocks) {
      Wv = M * spec.weight.Wp * M;  // p = M v
      Wq = spec.weight.Wq;
    }
    supplied_ = spec.cost == ControlCost::kSuppliedEnergy;
    if (supplied_) Wv += model.D;
    Av_ = sparse(Wv);
    Aq_ = sparse(Wq);
    Mterm_ = sparse(M);
    Kterm_ = sparse(model.K);
    input_weight_ = supplied_ ? Eigen::VectorXd::Zero(m_) : Eigen::VectorXd(spec.mu * h_ * model.u_max.array().square());

    // Dynamics blocks and row normalisation of the momentum rows.
    const Eigen::MatrixXd Pn = M + 0.5 * h_ * model.D, Po = 0.5 * h_ * model.D - M, Kh = 0.5 * h_ * model.K;
    const Eigen::MatrixXd Fh = -h_ * model.Fu * model.u_max.asDiagonal();
    row_scale_ = Eigen::VectorXd(n_);
    for (int i = 0; i < n_; ++i)
      row_scale_[i] = 1.0 / std::max({Pn.row(i).cwiseAbs().maxCoeff(), Kh.row(i).cwiseAbs().maxCoeff(),
                                      Fh.row(i).cwiseAbs().maxCoeff(), 1e-300});
    const Eigen::MatrixXd S = row_scale_.asDiagonal();
    Pn_ = sparse(S * Pn);
    Po_ = sparse(S * Po);
    Kh_ = sparse(S * Kh);
    Fh_ = sparse(S * Fh);
    build_structure();
  }

  Eigen::VectorXd x_;  // the solution, filled by finalize_solution
  Ipopt::SolverReturn status_ = Ipopt::UNASSIGNED;
  double objective_ = 0.0;

  int n_vars() const { return 2 * n_ * N_ + m_ * N_; }
  int v_index(int k) const { return (k - 1) * 2 * n_; }  // k >= 1
  int q_index(int k) const { return (k - 1) * 2 * n_ + n_; }
  int u_index(int k) const { return 2 * n_ * N_ + k * m_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = n_vars();
    m = 2 * n_ * N_;
    nnz_jac_g = static_cast<Index>(jac_.size());
    nnz_h_lag = static_cast<Index>(hess_.size());
    style = TNLP::C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    for (Index i = 0; i < n; ++i) {
      const bool input = i >= 2 * n_ * N_;
      x_l[i] = input ? -1.0 : -1e19;
      x_u[i] = input ? 1.0 : 1e19;
    }
    for (Index i = 0; i < m; ++i) g_l[i] = g_u[i] = 0.0;
    // k = 0: the known x_0 terms move to the right-hand side.
    const Eigen::VectorXd rhs_dyn = -(Po_ * v0_ + Kh_ * q0_);
    const Eigen::VectorXd rhs_kin = q0_ + 0.5 * h_ * v0_;
    for (int i = 0; i < n_; ++i) {
      g_l[i] = g_u[i] = rhs_dyn[i];
      g_l[n_ + i] = g_u[n_ + i] = rhs_kin[i];
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (init_z || init_lambda || !init_x) return false;
    // The uncontrolled trajectory: feasible.
    const auto disc = hil::model::discretise_midpoint(model_, h_);
    Eigen::VectorXd xs(2 * n_);
    xs.head(n_) = model_.M * v0_;
    xs.tail(n_) = q0_;
    const Eigen::MatrixXd Minv = model_.Q.topLeftCorner(n_, n_);
    for (int k = 1; k <= N_; ++k) {
      xs = disc.step(xs, Eigen::VectorXd::Zero(m_));
      Eigen::Map<Eigen::VectorXd>(x + v_index(k), n_) = Minv * xs.head(n_);
      Eigen::Map<Eigen::VectorXd>(x + q_index(k), n_) = xs.tail(n_);
    }
    for (Index i = 2 * n_ * N_; i < n; ++i) x[i] = 0.0;
    return true;
  }

  bool eval_f(Index, const Number* x, bool, Number& f) override {
    f = objective(x, nullptr);
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* g) override {
    Eigen::Map<Eigen::VectorXd> gv(g, n);
    objective(x, &gv);
    return true;
  }

  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    for (int k = 0; k < N_; ++k) {
      Eigen::Map<Eigen::VectorXd> dyn(g + 2 * n_ * k, n_), kin(g + 2 * n_ * k + n_, n_);
      const auto v1 = vmap(x, v_index(k + 1)), q1 = vmap(x, q_index(k + 1));
      const auto u = vmap(x, u_index(k), m_);
      dyn = Pn_ * v1 + Kh_ * q1 + Fh_ * u;
      kin = q1 - 0.5 * h_ * v1;
      if (k > 0) {
        const auto v = vmap(x, v_index(k)), q = vmap(x, q_index(k));
        dyn += Po_ * v + Kh_ * q;
        kin += -q - 0.5 * h_ * v;
      }
    }
    return true;
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index, Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (size_t i = 0; i < jac_.size(); ++i) {
        iRow[i] = jac_[i].row;
        jCol[i] = jac_[i].col;
      }
    } else {
      for (size_t i = 0; i < jac_.size(); ++i) values[i] = jac_[i].value;
    }
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index, Index* iRow,
              Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (size_t i = 0; i < hess_.size(); ++i) {
        iRow[i] = hess_[i].row;
        jCol[i] = hess_[i].col;
      }
    } else {
      for (size_t i = 0; i < hess_.size(); ++i) values[i] = obj_factor * hess_[i].value;
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number obj_value, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    x_ = Eigen::Map<const Eigen::VectorXd>(x, n);
    objective_ = obj_value;
  }

  Eigen::MatrixXd inputs() const {
    return Eigen::Map<const Eigen::MatrixXd>(x_.data() + 2 * n_ * N_, m_, N_);
  }

 private:
  Eigen::Map<const Eigen::VectorXd> vmap(const Number* x, int at, int len = -1) const {
    return Eigen::Map<const Eigen::VectorXd>(x + at, len < 0 ? n_ : len);
  }

  // The objective; gradient into *g if given.
  double objective(const Number* x, Eigen::Map<Eigen::VectorXd>* g) const {
    double f = 0.0;
    if (g) g->setZero();
    for (int k = 0; k < N_; ++k) {
      const Eigen::VectorXd vk = k == 0 ? v0_ : Eigen::VectorXd(vmap(x, v_index(k)));
      const Eigen::VectorXd qk = k == 0 ? q0_ : Eigen::VectorXd(vmap(x, q_index(k)));
      const Eigen::VectorXd vm = 0.5 * (vk + vmap(x, v_index(k + 1)));
      const Eigen::VectorXd qm = 0.5 * (qk + vmap(x, q_index(k + 1)));
      const Eigen::VectorXd Avm = Av_ * vm, Aqm = Aq_ * qm;
      f += h_ * (vm.dot(Avm) + qm.dot(Aqm));
      if (g) {
        // d/dv_k and d/dv_{k+1} of h vm^T A vm = h A vm each.
        g->segment(v_index(k + 1), n_) += h_ * Avm;
        g->segment(q_index(k + 1), n_) += h_ * Aqm;
        if (k > 0) {
          g->segment(v_index(k), n_) += h_ * Avm;
          g->segment(q_index(k), n_) += h_ * Aqm;
        }
      }
      if (!supplied_) {
        const auto u = vmap(x, u_index(k), m_);
        f += (u.array().square() * input_weight_.array()).sum();
        if (g) g->segment(u_index(k), m_) += 2.0 * (u.array() * input_weight_.array()).matrix();
      }
    }
    if (supplied_) {
      const auto vN = vmap(x, v_index(N_)), qN = vmap(x, q_index(N_));
      const Eigen::VectorXd MvN = Mterm_ * vN, KqN = Kterm_ * qN;
      f += 0.5 * (vN.dot(MvN) + qN.dot(KqN)) - H0_;
      if (g) {
        g->segment(v_index(N_), n_) += MvN;
        g->segment(q_index(N_), n_) += KqN;
      }
    }
    return f;
  }

  void add_block(std::vector<Triplet>& t, const Sparse& A, int row0, int col0, double scale, bool lower_only) {
    for (int c = 0; c < A.outerSize(); ++c)
      for (Sparse::InnerIterator it(A, c); it; ++it) {
        if (lower_only && it.row() < it.col()) continue;
        t.push_back({static_cast<Index>(row0 + it.row()), static_cast<Index>(col0 + it.col()), scale * it.value()});
      }
  }

  void build_structure() {
    const Sparse I = sparse(Eigen::MatrixXd::Identity(n_, n_));
    for (int k = 0; k < N_; ++k) {
      const int rd = 2 * n_ * k, rk = rd + n_;
      add_block(jac_, Pn_, rd, v_index(k + 1), 1.0, false);
      add_block(jac_, Kh_, rd, q_index(k + 1), 1.0, false);
      add_block(jac_, Fh_, rd, u_index(k), 1.0, false);
      add_block(jac_, I, rk, q_index(k + 1), 1.0, false);
      add_block(jac_, I, rk, v_index(k + 1), -0.5 * h_, false);
      if (k > 0) {
        add_block(jac_, Po_, rd, v_index(k), 1.0, false);
        add_block(jac_, Kh_, rd, q_index(k), 1.0, false);
        add_block(jac_, I, rk, q_index(k), -1.0, false);
        add_block(jac_, I, rk, v_index(k), -0.5 * h_, false);
      }
    }
    // Hessian (lower triangle): stage k couples (v_k, v_{k+1}) with h/2 [A A; A A].
    for (int k = 1; k <= N_; ++k) {
      const double diag = (k < N_) ? h_ : 0.5 * h_;
      add_block(hess_, Av_, v_index(k), v_index(k), diag, true);
      add_block(hess_, Aq_, q_index(k), q_index(k), diag, true);
      if (k < N_) {
        add_block(hess_, Av_, v_index(k + 1), v_index(k), 0.5 * h_, false);
        add_block(hess_, Aq_, q_index(k + 1), q_index(k), 0.5 * h_, false);
      }
    }
    if (supplied_) {
      add_block(hess_, Mterm_, v_index(N_), v_index(N_), 1.0, true);
      add_block(hess_, Kterm_, q_index(N_), q_index(N_), 1.0, true);
    } else {
      for (int k = 0; k < N_; ++k)
        for (int i = 0; i < m_; ++i)
          hess_.push_back({static_cast<Index>(u_index(k) + i), static_cast<Index>(u_index(k) + i), 2.0 * input_weight_[i]});
    }
  }

  int n_, m_, N_;
  double h_;
  OcpSpec spec_;
  const hil::model::PhModel& model_;
  Eigen::VectorXd v0_, q0_, row_scale_, input_weight_;
  double H0_ = 0.0;
  bool supplied_ = false;
  Sparse Av_, Aq_, Mterm_, Kterm_, Pn_, Po_, Kh_, Fh_;
  std::vector<Triplet> jac_, hess_;
};

}  // namespace

IpoptSolution solve_with_ipopt(const hil::model::PhModel& model, const OcpSpec& spec, const Eigen::VectorXd& x0,
                               const IpoptOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  Ipopt::SmartPtr<SparseOcpNlp> nlp = new SparseOcpNlp(model, spec, x0);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetNumericValue("tol", options.tol);
  app->Options()->SetIntegerValue("max_iter", options.max_iterations);
  app->Options()->SetIntegerValue("print_level", options.print_level);
  app->Options()->SetNumericValue("max_cpu_time", options.max_cpu_s);
  app->Options()->SetStringValue("linear_solver", options.linear_solver);
  app->Options()->SetStringValue("hessian_constant", "yes");
  app->Options()->SetStringValue("jac_c_constant", "yes");
  app->Options()->SetStringValue("jac_d_constant", "yes");
  app->Options()->SetStringValue("mu_strategy", "adaptive");
  app->Options()->SetStringValue("sb", "yes");
  if (app->Initialize() != Ipopt::Solve_Succeeded)
    throw std::runtime_error("solve_with_ipopt: Ipopt failed to initialise (check its options)");
  const Ipopt::ApplicationReturnStatus rc = app->OptimizeTNLP(nlp);
  IpoptSolution sol;
  sol.success = rc == Ipopt::Solve_Succeeded || rc == Ipopt::Solved_To_Acceptable_Level;
  sol.status = rc == Ipopt::Solve_Succeeded ? "Solve_Succeeded"
               : rc == Ipopt::Solved_To_Acceptable_Level ? "Solved_To_Acceptable_Level"
                                                          : "Ipopt return code " + std::to_string(static_cast<int>(rc));
  sol.iterations = Ipopt::IsValid(app->Statistics()) ? app->Statistics()->IterationCount() : -1;
  if (nlp->x_.size() > 0) {
    sol.v = nlp->inputs();
    sol.u_N = model.u_max.asDiagonal() * sol.v;
    sol.objective = nlp->objective_;
  }
  sol.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sol;
}

}  // namespace hil::mpc
