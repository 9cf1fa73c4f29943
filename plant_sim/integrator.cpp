// PlantIntegrator (plant_sim/integrator.hpp): the facade, the plant's equations in the chosen coordinates
// (detail::PlantCore) and the factory of the integration methods (plant_sim/integrator_method.hpp).
#include "plant_sim/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "plant_sim/integrator_method.hpp"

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

namespace detail {

std::unique_ptr<IntegrationMethod> make_integration_method(PlantCore& core, IntegratorOptions& options) {
  switch (options.method) {
    case Method::kCvodes: return make_cvodes_method(core, options);
    case Method::kArkode: return make_arkode_method(core, options);
    case Method::kModalExact: return make_modal_exact_method(core, options);
  }
  throw std::invalid_argument("PlantIntegrator: unknown integration method " +
                              std::to_string(static_cast<int>(options.method)));
}

void PlantCore::load_forcing(double t) const {
  int col = 0;
  for (const auto& load : loads) {
    load->signals(t, s.segment(col, load->n_signals()));
    col += load->n_signals();
  }
  work.noalias() = Ge * s;
}

void PlantCore::rhs(double t, const double* zz, double* zdot) const {
  // External load signals at t, projected (work = forcing on the modal velocities or on p).
  Eigen::Map<Eigen::VectorXd> zd(zdot, n);
  if (n_signals > 0) {
    load_forcing(t);
    work += fu;
  } else {
    work = fu;
  }
  if (coordinates == Coordinates::kModal) {
    for (int i = 0; i < n_dof; ++i) {
      const double v = zz[2 * i], eta = zz[2 * i + 1];
      zdot[2 * i] = -c[i] * v - w2[i] * eta + work[i];
      zdot[2 * i + 1] = v;
    }
  } else {
    Eigen::Map<const Eigen::VectorXd> p(zz, n_dof), q(zz + n_dof, n_dof);
    zd.head(n_dof).noalias() = -DMinv * p;
    zd.head(n_dof).noalias() -= K * q;
    zd.head(n_dof) += work;
    zd.tail(n_dof).noalias() = Minv * p;
  }
}

void PlantCore::quadrature_rhs(double t, const double* zz, double* qdot) const {
  if (coordinates == Coordinates::kModal) {
    double supplied = 0.0, dissipated = 0.0;
    for (int i = 0; i < n_dof; ++i) {
      const double v = zz[2 * i];
      supplied += fu[i] * v;
      dissipated += c[i] * v * v;
    }
    double external = 0.0;
    if (n_signals > 0) {
      load_forcing(t);
      for (int i = 0; i < n_dof; ++i) external += work[i] * zz[2 * i];
    }
    qdot[0] = supplied;
    qdot[1] = dissipated;
    qdot[2] = external;
  } else {
    Eigen::Map<const Eigen::VectorXd> p(zz, n_dof);
    const Eigen::VectorXd qdot_m_s = Minv * p;
    qdot[0] = fu.dot(qdot_m_s);
    qdot[1] = p.dot(Sdiss * p);
    double external = 0.0;
    if (n_signals > 0) {
      load_forcing(t);
      external = work.dot(qdot_m_s);
    }
    qdot[2] = external;
  }
}

namespace {

// The column block of Eigen 3.4's column-major matrix-vector product (GeneralMatrixVector.h) for a rows x cols
// matrix: every output entry is sum over blocks of (0 + a_i,j b_j + a_i,j+1 b_j+1 + ... over the block, in
// column order), the blocks added to the result in order.
Eigen::Index eigen_gemv_block(Eigen::Index rows, Eigen::Index cols) {
  return cols < 128 ? cols : (rows * static_cast<Eigen::Index>(sizeof(double)) < 32000 ? 16 : 4);
}

using Packet = Eigen::internal::packet_traits<double>::type;
constexpr Eigen::Index kPacket = Eigen::internal::unpacket_traits<Packet>::size;

// One column block in one pass over the rows: y[i] = (0 + a_0[i] b_0 + a_1[i] b_1 + ... in column order) + y[i]
// for each of n_out products that share the block's columns a_k (n_out 1: y0 = A b0; 2: y0 = A b0 and y1 = A b1).
// Eigen's pmadd (a b + c) per entry and padd for the block's sum, so every row has the roundings of the chain
// Eigen's column-major product forms (vectorised or not: the packets' lanes are rows). NB > 0: a block of NB
// columns unrolled; NB = 0: nb columns.
template <int NB, int n_out>
void block_pass(const double* const* a, const double* b0, const double* b1, int nb, Eigen::Index rows, double* y0,
                double* y1) {
  using namespace Eigen::internal;
  const int n = NB > 0 ? NB : nb;
  Packet B0[NB > 0 ? NB : 1], B1[NB > 0 ? NB : 1];
  if constexpr (NB > 0) {
    for (int k = 0; k < NB; ++k) {
      B0[k] = pset1<Packet>(b0[k]);
      if constexpr (n_out == 2) B1[k] = pset1<Packet>(b1[k]);
    }
  }
  Eigen::Index i = 0;
  if constexpr (NB > 0) {
    for (; i + kPacket <= rows; i += kPacket) {
      Packet c0 = pset1<Packet>(0.0), c1 = c0;
      for (int k = 0; k < NB; ++k) {
        const Packet ak = ploadu<Packet>(a[k] + i);
        c0 = pmadd(ak, B0[k], c0);
        if constexpr (n_out == 2) c1 = pmadd(ak, B1[k], c1);
      }
      pstoreu(y0 + i, padd(c0, ploadu<Packet>(y0 + i)));
      if constexpr (n_out == 2) pstoreu(y1 + i, padd(c1, ploadu<Packet>(y1 + i)));
    }
  }
  for (; i < rows; ++i) {
    double c0 = 0.0, c1 = 0.0;
    for (int k = 0; k < n; ++k) {
      c0 += a[k][i] * b0[k];
      if constexpr (n_out == 2) c1 += a[k][i] * b1[k];
    }
    y0[i] += c0;
    if constexpr (n_out == 2) y1[i] += c1;
  }
}

// y0 = A b0 (and y1 = A b1 when b1) for a column-major A (rows x cols) in exactly the arithmetic of Eigen's A * b
// (eigen_gemv_block's blocks), one pass over A: the block's columns side by side (column pointers in cols).
void chained_gemv(const double* A, Eigen::Index rows, Eigen::Index cols, Eigen::Index block, const double* b0,
                  double* y0, const double* b1 = nullptr, double* y1 = nullptr) {
  std::fill(y0, y0 + rows, 0.0);
  if (b1) std::fill(y1, y1 + rows, 0.0);
  const double* fixed[16];
  std::vector<const double*> many(block > 16 ? static_cast<std::size_t>(block) : 0);  // small models: cols < 128
  const double** a = block > 16 ? many.data() : fixed;
  for (Eigen::Index j2 = 0; j2 < cols; j2 += block) {
    const int nb = static_cast<int>(std::min(block, cols - j2));
    for (int k = 0; k < nb; ++k) a[k] = A + (j2 + k) * rows;
    const double* c0 = b0 + j2;
    const double* c1 = b1 ? b1 + j2 : nullptr;
    if (nb == 16) b1 ? block_pass<16, 2>(a, c0, c1, nb, rows, y0, y1) : block_pass<16, 1>(a, c0, c1, nb, rows, y0, y1);
    else if (nb == 8) b1 ? block_pass<8, 2>(a, c0, c1, nb, rows, y0, y1) : block_pass<8, 1>(a, c0, c1, nb, rows, y0, y1);
    else if (nb == 4) b1 ? block_pass<4, 2>(a, c0, c1, nb, rows, y0, y1) : block_pass<4, 1>(a, c0, c1, nb, rows, y0, y1);
    else b1 ? block_pass<0, 2>(a, c0, c1, nb, rows, y0, y1) : block_pass<0, 1>(a, c0, c1, nb, rows, y0, y1);
  }
}

}  // namespace

void modal_to_physical(const PlantCore& c, const Eigen::VectorXd& z, Eigen::VectorXd& x) {
  const Eigen::Index nd = c.n_dof;
  // q = Phi eta and q' = Phi v in one pass over Phi; q in the arithmetic of Eigen's Phi * eta (chained_gemv),
  // the same to the bit as before.
  double* eta = c.acc.data();
  double* v = c.acc.data() + nd;
  for (Eigen::Index i = 0; i < nd; ++i) {
    v[i] = z[2 * i];
    eta[i] = z[2 * i + 1];
  }
  chained_gemv(c.Phi.data(), nd, nd, eigen_gemv_block(nd, nd), eta, x.data() + nd, v, c.qdot.data());
  if (c.sparse_mass) {
    x.head(nd).noalias() = c.M_sparse * c.qdot;  // p = M q': round-off against (M Phi) v
  } else {
    x.head(nd).noalias() = c.MPhi * Eigen::Map<const Eigen::VectorXd>(v, nd);
  }
}

OutputMap::OutputMap(const PlantCore& core, const Eigen::MatrixXd& C_physical)
    : n_rows(static_cast<int>(C_physical.rows())), modal(core.coordinates == Coordinates::kModal) {
  if (!modal) {
    C = C_physical;
    return;
  }
  const int nd = core.n_dof;
  const Eigen::MatrixXd CT = C_physical * core.T;  // columns 2i: v_i, 2i + 1: eta_i
  block_state = eigen_gemv_block(CT.rows(), CT.cols());
  block_modes = std::max<Eigen::Index>(1, block_state / 2);  // CT's blocks start at even columns: whole modes
  for (int r = 0; r < n_rows; ++r) {
    bool reads_v = false, reads_eta = false;
    for (int i = 0; i < nd && !(reads_v && reads_eta); ++i) {
      reads_v = reads_v || CT(r, 2 * i) != 0.0;
      reads_eta = reads_eta || CT(r, 2 * i + 1) != 0.0;
    }
    if (reads_v && reads_eta) rows_both.push_back(r);
    else if (reads_v) rows_v.push_back(r);
    else if (reads_eta) rows_eta.push_back(r);
  }
  A_v.resize(static_cast<int>(rows_v.size()), nd);
  A_eta.resize(static_cast<int>(rows_eta.size()), nd);
  A_both.resize(static_cast<int>(rows_both.size()), CT.cols());
  for (int k = 0; k < A_v.rows(); ++k)
    for (int i = 0; i < nd; ++i) A_v(k, i) = CT(rows_v[k], 2 * i);
  for (int k = 0; k < A_eta.rows(); ++k)
    for (int i = 0; i < nd; ++i) A_eta(k, i) = CT(rows_eta[k], 2 * i + 1);
  for (int k = 0; k < A_both.rows(); ++k) A_both.row(k) = CT.row(rows_both[k]);
  y_v.resize(A_v.rows());
  y_eta.resize(A_eta.rows());
  y_both.resize(A_both.rows());
  v.resize(nd);
  eta.resize(nd);
}

void OutputMap::evaluate(const PlantCore& core, Eigen::VectorXd& y) const {
  if (!modal) {
    y.noalias() = C * core.z;
    return;
  }
  for (int i = 0; i < core.n_dof; ++i) {
    v[i] = core.z[2 * i];
    eta[i] = core.z[2 * i + 1];
  }
  y.resize(n_rows);
  y.setZero();  // rows no part reads
  if (!rows_v.empty()) {
    chained_gemv(A_v.data(), A_v.rows(), A_v.cols(), block_modes, v.data(), y_v.data());
    for (int k = 0; k < A_v.rows(); ++k) y[rows_v[k]] = y_v[k];
  }
  if (!rows_eta.empty()) {
    chained_gemv(A_eta.data(), A_eta.rows(), A_eta.cols(), block_modes, eta.data(), y_eta.data());
    for (int k = 0; k < A_eta.rows(); ++k) y[rows_eta[k]] = y_eta[k];
  }
  if (!rows_both.empty()) {
    chained_gemv(A_both.data(), A_both.rows(), A_both.cols(), block_state, core.z.data(), y_both.data());
    for (int k = 0; k < A_both.rows(); ++k) y[rows_both[k]] = y_both[k];
  }
}

}  // namespace detail

PlantIntegrator::PlantIntegrator(const model::PhModel& model, IntegratorOptions options,
                                 std::vector<std::shared_ptr<const ExternalLoad>> loads)
    : options_(options), core_(std::make_unique<detail::PlantCore>()) {
  detail::PlantCore& c = *core_;
  c.model = model;
  c.loads = std::move(loads);
  const model::PhModel& mdl = c.model;
  c.n = mdl.n_state();
  c.n_dof = mdl.n_dof();
  c.m = mdl.n_inputs();
  const int n = c.n, n_dof = c.n_dof;
  if (n != 2 * n_dof || mdl.K.rows() != n_dof || mdl.D.rows() != n_dof || mdl.Fu.rows() != n_dof)
    throw std::invalid_argument("PlantIntegrator: inconsistent model '" + mdl.name +
                                "': n_state must be 2 n_dof and M, D, K, Fu must have n_dof rows");
  if (!(options_.relative_tolerance > 0.0) || !(options_.absolute_tolerance_fraction > 0.0))
    throw std::invalid_argument("PlantIntegrator: tolerances must be positive");

  // External load patterns, stacked.
  c.n_signals = 0;
  for (const auto& load : c.loads) {
    if (!load || load->pattern().rows() != n_dof)
      throw std::invalid_argument("PlantIntegrator: an external load's pattern must have n_dof rows");
    c.n_signals += load->n_signals();
  }
  Eigen::MatrixXd P(n_dof, c.n_signals);
  {
    int col = 0;
    for (const auto& load : c.loads) {
      P.middleCols(col, load->n_signals()) = load->pattern();
      col += load->n_signals();
    }
  }

  // Try the modal coordinates.
  bool modal = false;
  Eigen::MatrixXd Phi;
  if (options_.coordinates != Coordinates::kPhysical) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(mdl.K, mdl.M);
    if (eig.info() == Eigen::Success) {
      Phi = eig.eigenvectors();  // Phi^T M Phi = I
      const Eigen::MatrixXd Cm = Phi.transpose() * mdl.D * Phi;
      bool classical = true;
      for (int j = 0; j < n_dof && classical; ++j)
        for (int i = 0; i < n_dof; ++i) {
          if (i == j) continue;
          const double bound =
              options_.modal_damping_tolerance * std::sqrt(std::abs(Cm(i, i) * Cm(j, j))) + 1e-300;
          if (std::abs(Cm(i, j)) > bound) { classical = false; break; }
        }
      if (classical) {
        modal = true;
        c.c = Cm.diagonal();
        c.w2 = eig.eigenvalues().cwiseMax(0.0);
      }
    }
    if (!modal && options_.coordinates == Coordinates::kModal)
      throw std::invalid_argument("PlantIntegrator: model '" + mdl.name +
                                  "' is not classically damped (Phi^T D Phi is not diagonal); use "
                                  "Coordinates::kPhysical or kAuto");
  }
  c.coordinates = modal ? Coordinates::kModal : Coordinates::kPhysical;

  if (modal) {
    c.T = Eigen::MatrixXd::Zero(n, n);
    c.T_inv = Eigen::MatrixXd::Zero(n, n);
    const Eigen::MatrixXd MPhi = mdl.M * Phi;
    for (int i = 0; i < n_dof; ++i) {
      c.T.col(2 * i).head(n_dof) = MPhi.col(i);
      c.T.col(2 * i + 1).tail(n_dof) = Phi.col(i);
      c.T_inv.row(2 * i).head(n_dof) = Phi.col(i).transpose();
      c.T_inv.row(2 * i + 1).tail(n_dof) = MPhi.col(i).transpose();
    }
    c.Gu = Phi.transpose() * mdl.Fu;
    c.Ge = Phi.transpose() * P;
    c.Phi = Phi;
    // state(): p = M (Phi v) with the sparse M where M is sparse (assembled buildings: a few non-zeros per row),
    // else (M Phi) v.
    const Eigen::Index nnz = (mdl.M.array() != 0.0).count();
    c.sparse_mass = 8 * nnz <= static_cast<Eigen::Index>(n_dof) * n_dof;
    if (c.sparse_mass) {
      c.M_sparse = mdl.M.sparseView(1.0, 0.0);  // every non-zero kept (reference 1, epsilon 0: exact zeros only)
      c.M_sparse.makeCompressed();
    } else {
      c.MPhi = MPhi;
    }
    c.qdot = Eigen::VectorXd::Zero(n_dof);
    c.acc = Eigen::VectorXd::Zero(2 * n_dof);
    c.omega.resize(n_dof);
    for (int i = 0; i < n_dof; ++i) c.omega[i] = std::sqrt(c.w2[i]);
  } else {
    Eigen::LLT<Eigen::MatrixXd> llt(mdl.M);
    if (llt.info() != Eigen::Success)
      throw std::invalid_argument("PlantIntegrator: M of model '" + mdl.name + "' is not positive definite");
    c.Minv = llt.solve(Eigen::MatrixXd::Identity(n_dof, n_dof));
    c.DMinv = mdl.D * c.Minv;
    c.K = mdl.K;
    c.Sdiss = c.Minv * mdl.D * c.Minv;
    c.Gu = mdl.Fu;
    c.Ge = P;
  }

  c.u = Eigen::VectorXd::Zero(c.m);
  c.work = Eigen::VectorXd::Zero(n_dof);
  c.fu = Eigen::VectorXd::Zero(n_dof);
  c.s = Eigen::VectorXd::Zero(c.n_signals);
  c.abstol = Eigen::VectorXd::Zero(n);

  method_ = detail::make_integration_method(c, options_);
  reset(mdl.x0.size() == n ? mdl.x0 : Eigen::VectorXd::Zero(n), 0.0);
}

PlantIntegrator::~PlantIntegrator() = default;

void PlantIntegrator::reset(const Eigen::VectorXd& x0, double t0_s) {
  detail::PlantCore& c = *core_;
  const int n = c.n, n_dof = c.n_dof;
  if (x0.size() != n || !x0.allFinite())
    throw std::invalid_argument("PlantIntegrator::reset: x0 must be finite with n_state = " + std::to_string(n) +
                                " entries (got " + std::to_string(x0.size()) + ")");
  c.z = c.coordinates == Coordinates::kModal ? Eigen::VectorXd(c.T_inv * x0) : x0;
  c.t_s = t0_s;
  c.quad[0] = c.quad[1] = c.quad[2] = 0.0;
  c.u.setZero();
  c.h0_J = hamiltonian_J();

  // Energy-norm absolute tolerances.
  const double e_ref = std::max(c.h0_J, options_.energy_floor_J);
  const double a = options_.absolute_tolerance_fraction * std::sqrt(2.0 * e_ref);
  if (c.coordinates == Coordinates::kModal) {
    for (int i = 0; i < n_dof; ++i) {
      c.abstol[2 * i] = a;
      c.abstol[2 * i + 1] = a / std::max(c.omega[i], 1.0);
    }
  } else {
    for (int i = 0; i < n_dof; ++i) {
      c.abstol[i] = a * std::sqrt(c.model.M(i, i));
      c.abstol[n_dof + i] = a / std::sqrt(std::max(c.model.K(i, i), 1e-300));
    }
  }
  method_->reset();
  c.needs_restart = true;
}

void PlantIntegrator::set_forces(const Eigen::VectorXd& u_N) {
  detail::PlantCore& c = *core_;
  if (u_N.size() != c.m || !u_N.allFinite())
    throw std::invalid_argument("PlantIntegrator::set_forces: forces must be finite with n_inputs = " +
                                std::to_string(c.m) + " entries (got " + std::to_string(u_N.size()) + ")");
  if (u_N == c.u) return;  // unchanged: no discontinuity, keep the BDF history
  c.u = u_N;
  c.needs_restart = true;
}

void PlantIntegrator::hold_forces_until(double t_s) { core_->horizon_s = t_s; }

void PlantIntegrator::advance_to(double t_s) {
  if (!(t_s >= core_->t_s))
    throw std::invalid_argument("PlantIntegrator::advance_to: time must not go backwards (at " +
                                std::to_string(core_->t_s) + " s, asked for " + std::to_string(t_s) + " s)");
  if (t_s == core_->t_s) return;
  method_->advance_to(t_s);
}

double PlantIntegrator::time_s() const { return core_->t_s; }
Coordinates PlantIntegrator::coordinates() const { return core_->coordinates; }
const Eigen::VectorXd& PlantIntegrator::forces_N() const { return core_->u; }
double PlantIntegrator::supplied_J() const { return core_->quad[0]; }
double PlantIntegrator::dissipated_J() const { return core_->quad[1]; }
double PlantIntegrator::external_J() const { return core_->quad[2]; }
double PlantIntegrator::initial_hamiltonian_J() const { return core_->h0_J; }
const std::vector<double>& PlantIntegrator::natural_frequencies_rad_s() const { return core_->omega; }
IntegratorStats PlantIntegrator::stats() const { return method_->stats(); }

Eigen::VectorXd PlantIntegrator::state() const {
  Eigen::VectorXd x(core_->n);
  state(x);
  return x;
}

void PlantIntegrator::state(Eigen::VectorXd& x) const {
  const detail::PlantCore& c = *core_;
  if (c.coordinates != Coordinates::kModal) {
    x = c.z;
    return;
  }
  x.resize(c.n);
  detail::modal_to_physical(c, c.z, x);
}

int PlantIntegrator::prepare_output(const Eigen::MatrixXd& C) {
  if (C.cols() != core_->n)
    throw std::invalid_argument("PlantIntegrator::prepare_output: C must have n_state = " + std::to_string(core_->n) +
                                " columns (got " + std::to_string(C.cols()) + ")");
  output_maps_.push_back(std::make_unique<detail::OutputMap>(*core_, C));
  return static_cast<int>(output_maps_.size()) - 1;
}

Eigen::VectorXd PlantIntegrator::output(int handle) const {
  Eigen::VectorXd y;
  output(handle, y);
  return y;
}

void PlantIntegrator::output(int handle, Eigen::VectorXd& y) const {
  if (handle < 0 || handle >= static_cast<int>(output_maps_.size()))
    throw std::out_of_range("PlantIntegrator::output: no output " + std::to_string(handle) +
                            " (prepare_output() returned 0.." + std::to_string(output_maps_.size()) + " - 1)");
  output_maps_[handle]->evaluate(*core_, y);
}

double PlantIntegrator::hamiltonian_J() const {
  const detail::PlantCore& c = *core_;
  if (c.coordinates == Coordinates::kModal) {
    double h = 0.0;
    for (int i = 0; i < c.n_dof; ++i) h += c.z[2 * i] * c.z[2 * i] + c.w2[i] * c.z[2 * i + 1] * c.z[2 * i + 1];
    return 0.5 * h;
  }
  return model::hamiltonian(c.model, c.z);
}

double PlantIntegrator::energy_residual_J() const {
  return hamiltonian_J() + dissipated_J() - supplied_J() - external_J() - core_->h0_J;
}

}  // namespace hil::plant
