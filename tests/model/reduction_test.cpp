// Modal reduction of the paper tower: structure (J, R, Q form, passivity), the maps V and W, and the error
// of the actuator-to-sensor frequency response falling as the number of kept modes grows.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <iostream>
#include <numbers>
#include <random>

#include "model/building.hpp"
#include "model/reduction.hpp"
#include "tests/model/test_paths.hpp"

namespace {

using namespace hil::model;

const PhModel& paper() {
  static const PhModel m = load_model(hil::test::paper_building());
  return m;
}

// G(i w) = C (i w I - A)^-1 B at each frequency of the grid, stacked.
std::vector<Eigen::MatrixXcd> frequency_response(const PhModel& m, const std::vector<double>& f_hz) {
  const Eigen::MatrixXcd A = m.A().cast<std::complex<double>>();
  const Eigen::MatrixXcd B = m.B.cast<std::complex<double>>();
  const Eigen::MatrixXcd C = m.C.cast<std::complex<double>>();
  std::vector<Eigen::MatrixXcd> G;
  for (double f : f_hz) {
    const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f);
    Eigen::MatrixXcd X = s * Eigen::MatrixXcd::Identity(A.rows(), A.cols()) - A;
    G.push_back(C * X.partialPivLu().solve(B));
  }
  return G;
}

double relative_error(const std::vector<Eigen::MatrixXcd>& G, const std::vector<Eigen::MatrixXcd>& Gr) {
  double num = 0.0, den = 0.0;
  for (std::size_t k = 0; k < G.size(); ++k) {
    num += (G[k] - Gr[k]).squaredNorm();
    den += G[k].squaredNorm();
  }
  return std::sqrt(num / den);
}

std::vector<double> grid_hz() {
  constexpr int kPoints = 30;
  constexpr double kLow_hz = 0.5, kHigh_hz = 60.0;  // covers the lowest ~15 modes and the quasi-static band
  std::vector<double> f;
  for (int i = 0; i < kPoints; ++i) f.push_back(kLow_hz * std::pow(kHigh_hz / kLow_hz, i / (kPoints - 1.0)));
  return f;
}

TEST(ModalReduction, KeepsThePortHamiltonianStructure) {
  const PhModel& m = paper();
  ReductionOptions opt;
  opt.n_modes = 20;
  const ReducedModel red = reduce_modal(m, opt);
  const PhModel& r = red.model;
  EXPECT_EQ(red.n_modes, 20);
  EXPECT_EQ(r.n_dof(), 20);
  EXPECT_EQ(r.n_state(), 40);
  EXPECT_EQ(red.order(), 40);
  EXPECT_EQ(r.n_inputs(), m.n_inputs());
  EXPECT_EQ(r.n_sensors(), m.n_sensors());
  EXPECT_LT((r.J + r.J.transpose()).norm(), 1e-15);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(r.R).eigenvalues().minCoeff(), -1e-12 * r.R.norm());
  // Rayleigh damping decouples the modes: M_r = I, K_r and D_r diagonal.
  EXPECT_LT((r.M - Eigen::MatrixXd::Identity(20, 20)).norm(), 1e-12);
  const Eigen::MatrixXd Koff = r.K - Eigen::MatrixXd(r.K.diagonal().asDiagonal());
  const Eigen::MatrixXd Doff = r.D - Eigen::MatrixXd(r.D.diagonal().asDiagonal());
  EXPECT_LT(Koff.norm(), 1e-9 * r.K.norm());
  EXPECT_LT(Doff.norm(), 1e-9 * r.D.norm());
  // W^T V = I and the energy of V x_r is H_r(x_r).
  EXPECT_LT((red.W.transpose() * red.V - Eigen::MatrixXd::Identity(40, 40)).norm(), 1e-9);
  std::mt19937 rng(1);
  std::normal_distribution<double> N(0.0, 1.0);
  Eigen::VectorXd xr(40);
  for (int i = 0; i < 40; ++i) xr(i) = N(rng);
  EXPECT_NEAR(hamiltonian(r, xr), hamiltonian(m, red.V * xr), 1e-9 * hamiltonian(r, xr));
  // The natural frequencies are the full model's lowest 20.
  const Eigen::VectorXd f = natural_frequencies_hz(m, 20);
  EXPECT_LT((red.frequencies_hz - f).cwiseAbs().maxCoeff(), 1e-8 * f.maxCoeff());
  // The collocated output is y = F_u^T q' in both.
  EXPECT_LT((output(r, xr) - output(m, red.V * xr)).norm(), 1e-9 * output(r, xr).norm());
}

TEST(ModalReduction, ReducedModelIsPassive) {
  // The midpoint energy balance of the reduced model over 300 steps with random admissible inputs.
  ReductionOptions opt;
  opt.max_frequency_hz = 100.0;
  const ReducedModel red = reduce_modal(paper(), opt);
  const PhModel& r = red.model;
  const double h = 1.0 / 300;
  const MidpointDiscretisation d = discretise_midpoint(r, h);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Eigen::VectorXd x = r.x0;
  double worst = 0.0;
  for (int k = 0; k < 300; ++k) {
    Eigen::VectorXd u(r.n_inputs());
    for (int i = 0; i < u.size(); ++i) u(i) = U(rng) * r.u_max(i);
    const Eigen::VectorXd x1 = d.step(x, u);
    const StepEnergy e = midpoint_step_energy(r, h, x, x1, u);
    const double lhs = hamiltonian(r, x1) - hamiltonian(r, x);
    EXPECT_GE(e.dissipated_J, 0.0);
    const double scale = std::max({hamiltonian(r, x), hamiltonian(r, x1), std::abs(e.supplied_J), e.dissipated_J});
    worst = std::max(worst, std::abs(lhs - (e.supplied_J - e.dissipated_J)) / scale);
    x = x1;
  }
  EXPECT_LT(worst, 1e-12);
  // Without input the reduced energy only falls.
  Eigen::VectorXd z = r.x0;
  const Eigen::VectorXd u0 = Eigen::VectorXd::Zero(r.n_inputs());
  for (int k = 0; k < 300; ++k) {
    const Eigen::VectorXd z1 = d.step(z, u0);
    EXPECT_LE(hamiltonian(r, z1), hamiltonian(r, z) * (1.0 + 1e-14));
    z = z1;
  }
}

TEST(ModalReduction, ResponseErrorFallsAsModesAreAdded) {
  const PhModel& m = paper();
  const std::vector<double> f = grid_hz();
  const auto G = frequency_response(m, f);
  double previous = std::numeric_limits<double>::infinity();
  for (int r : {6, 12, 24, 48, 96, 152}) {
    ReductionOptions opt;
    opt.n_modes = r;
    const ReducedModel red = reduce_modal(m, opt);
    const double err = relative_error(G, frequency_response(red.model, f));
    std::cout << "r = " << r << ": relative actuator-to-sensor response error " << err << "\n";
    EXPECT_LT(err, previous) << "r = " << r;
    previous = err;
  }
  EXPECT_LT(previous, 1e-8);  // all modes: the same system
}

TEST(ModalReduction, StaticCorrectionIsExactAtZeroFrequencyAndForTheInitialState) {
  const PhModel& m = paper();
  ReductionOptions opt;
  opt.n_modes = 12;
  opt.static_correction = true;
  const ReducedModel red = reduce_modal(m, opt);
  EXPECT_EQ(red.n_modes, 12);
  EXPECT_GT(red.n_static, 0);
  EXPECT_LE(red.n_static, m.n_inputs() + 2);
  const PhModel& r = red.model;
  // Still diagonal (Rayleigh-Ritz) and passive.
  const Eigen::MatrixXd Koff = r.K - Eigen::MatrixXd(r.K.diagonal().asDiagonal());
  EXPECT_LT(Koff.norm(), 1e-9 * r.K.norm());
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(r.R).eigenvalues().minCoeff(), -1e-12 * r.R.norm());
  // Static response of every sensor to every actuator: C_q K^-1 F_u.
  const int n = m.n_dof(), nr = r.n_dof();
  const Eigen::MatrixXd G0 = m.C.rightCols(n) * m.K.llt().solve(m.Fu);
  const Eigen::MatrixXd G0r = r.C.rightCols(nr) * r.K.llt().solve(r.Fu);
  EXPECT_LT((G0 - G0r).norm(), 1e-8 * G0.norm());
  // The initial static deflection is represented exactly, so is its energy.
  EXPECT_NEAR(hamiltonian(r, r.x0), hamiltonian(m, m.x0), 1e-9 * hamiltonian(m, m.x0));
  EXPECT_LT((red.V * r.x0 - m.x0).norm(), 1e-9 * m.x0.norm());
  // And it beats plain truncation at the same number of modes.
  const std::vector<double> f = grid_hz();
  const auto G = frequency_response(m, f);
  ReductionOptions plain;
  plain.n_modes = 12;
  const double err_plain = relative_error(G, frequency_response(reduce_modal(m, plain).model, f));
  const double err_static = relative_error(G, frequency_response(r, f));
  std::cout << "12 modes: error " << err_plain << " plain, " << err_static << " with static correction\n";
  EXPECT_LT(err_static, err_plain);
}

TEST(ModalReduction, FrequencyCutOffSelectsModes) {
  const PhModel& m = paper();
  const Eigen::VectorXd f = natural_frequencies_hz(m);
  ReductionOptions opt;
  opt.max_frequency_hz = 30.0;
  const ReducedModel red = reduce_modal(m, opt);
  EXPECT_EQ(red.n_modes, static_cast<int>((f.array() <= 30.0).count()));
  opt.n_modes = 3;  // the tighter criterion wins
  EXPECT_EQ(reduce_modal(m, opt).n_modes, 3);
  ReductionOptions none;
  none.max_frequency_hz = 1.0;  // below the first mode
  EXPECT_THROW(reduce_modal(m, none), std::invalid_argument);
}

}  // namespace
