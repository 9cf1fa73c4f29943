// PlantIntegrator against exact solutions: the uncontrolled decay of the paper tower and of a synthetic chain
// in H(t), forced responses against the matrix exponential, and the energy account closing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_band.h>

#include "model/building.hpp"
#include "plant_sim/fast_kernels.hpp"
#include "plant_sim/integrator.hpp"
#include "tests/plant_sim/test_models.hpp"

namespace {
using hil::plant::Coordinates;
using hil::plant::IntegratorOptions;
using hil::plant::PlantIntegrator;
namespace t = hil::plant::test;

constexpr double kPaperHorizonS = 1.0;   // the paper's T
constexpr int kPaperGridPoints = 301;    // the paper's grid
constexpr double kHRelTolerance = 1e-6;
constexpr double kEnergyTolerance = 1e-6;  // of the initial energy

using t::chain_forced_options;

TEST(Integrator, ChainDecayMatchesExactSolutionInBothCoordinates) {
  const auto model = t::chain_model(6, 3);
  const t::ModalReference reference(model);
  for (Coordinates c : {Coordinates::kModal, Coordinates::kPhysical}) {
    SCOPED_TRACE(hil::plant::coordinates_name(c));
    IntegratorOptions options;
    options.coordinates = c;
    PlantIntegrator integrator(model, options);
    ASSERT_EQ(integrator.coordinates(), c);
    const double h0 = integrator.hamiltonian_J();
    EXPECT_NEAR(h0, hil::model::hamiltonian(model, model.x0), 1e-12 * h0);
    for (int k = 1; k < kPaperGridPoints; ++k) {
      const double time = kPaperHorizonS * k / (kPaperGridPoints - 1);
      integrator.advance_to(time);
      const double h_ref = reference.hamiltonian(time);
      ASSERT_NEAR(integrator.hamiltonian_J(), h_ref, kHRelTolerance * h_ref) << "t = " << time;
    }
    EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * h0);
    EXPECT_GT(integrator.dissipated_J(), 0.5 * h0);
  }
}

TEST(Integrator, NonClassicalDampingFallsBackToPhysicalCoordinates) {
  const auto model = t::chain_model(5, 2, /*rayleigh=*/false);
  PlantIntegrator integrator(model);
  EXPECT_EQ(integrator.coordinates(), Coordinates::kPhysical);
  IntegratorOptions modal;
  modal.coordinates = Coordinates::kModal;
  EXPECT_THROW(PlantIntegrator(model, modal), std::invalid_argument);
}

TEST(Integrator, ForcedResponseMatchesMatrixExponentialAndEnergyCloses) {
  for (bool rayleigh : {true, false}) {
    SCOPED_TRACE(rayleigh ? "rayleigh" : "non-classical");
    const auto model = t::chain_model(6, 3, rayleigh);
    PlantIntegrator integrator(model, chain_forced_options());
    const Eigen::MatrixXd A = model.A();
    Eigen::VectorXd x = model.x0;
    const double h0 = integrator.hamiltonian_J();
    const double dt = 0.01;
    for (int k = 0; k < 100; ++k) {
      Eigen::VectorXd u(3);
      u << 800.0 * std::sin(0.3 * k), -500.0 * std::cos(0.2 * k), (k % 7) * 100.0;
      integrator.set_forces(u);
      integrator.advance_to((k + 1) * dt);
      x = t::exact_step(A, model.B, x, u, dt);
      const Eigen::VectorXd got = integrator.state();
      ASSERT_LT((got - x).norm(), 1e-6 * (x.norm() + model.x0.norm())) << "step " << k;
    }
    EXPECT_NEAR(integrator.hamiltonian_J(), hil::model::hamiltonian(model, x), 1e-6 * h0);
    EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * h0);
    EXPECT_NE(integrator.supplied_J(), 0.0);
    EXPECT_EQ(integrator.stats().restarts, 100);
  }
}

TEST(Integrator, RejectsBadArguments) {
  const auto model = t::chain_model(4, 2);
  PlantIntegrator integrator(model);
  EXPECT_THROW(integrator.set_forces(Eigen::VectorXd::Zero(3)), std::invalid_argument);
  Eigen::VectorXd nan_u = Eigen::VectorXd::Zero(2);
  nan_u[1] = std::nan("");
  EXPECT_THROW(integrator.set_forces(nan_u), std::invalid_argument);
  integrator.advance_to(0.1);
  EXPECT_THROW(integrator.advance_to(0.05), std::invalid_argument);
}

// The paper's tower: uncontrolled decay over the paper's 1 s on its grid, against the exact modal solution,
// to 1e-6 RELATIVE to H(t) (which falls to 5e-5 H(0) at 1 s): this needs the tight tolerances below.
TEST(Integrator, PaperTowerDecayMatchesExactSolution) {
  const auto model = hil::model::load_model(t::paper_building_file());
  ASSERT_EQ(model.n_state(), 304);
  const t::ModalReference reference(model);
  IntegratorOptions tight;
  tight.relative_tolerance = 1e-10;
  tight.absolute_tolerance_fraction = 1e-12;
  PlantIntegrator integrator(model, tight);
  EXPECT_EQ(integrator.coordinates(), Coordinates::kModal);
  const double h0 = integrator.hamiltonian_J();
  EXPECT_NEAR(h0, hil::model::hamiltonian(model, model.x0), 1e-9 * h0);
  double worst = 0.0;
  for (int k = 1; k < kPaperGridPoints; ++k) {
    const double time = kPaperHorizonS * k / (kPaperGridPoints - 1);
    integrator.advance_to(time);
    const double h_ref = reference.hamiltonian(time);
    worst = std::max(worst, std::abs(integrator.hamiltonian_J() - h_ref) / h_ref);
    ASSERT_NEAR(integrator.hamiltonian_J(), h_ref, kHRelTolerance * h_ref) << "t = " << time;
  }
  const auto s = integrator.stats();
  std::printf("paper tower: H0 = %.6f J, H(1 s) = %.6g J, dissipated %.6f J, residual %.3g J, worst rel. H error "
              "%.3g, %ld steps, %ld rhs, %ld setups\n",
              h0, integrator.hamiltonian_J(), integrator.dissipated_J(), integrator.energy_residual_J(), worst,
              s.steps, s.rhs_evaluations, s.linear_solver_setups);
  EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * h0);
  // Physical state and the model's own H agree with the modal one.
  EXPECT_NEAR(hil::model::hamiltonian(model, integrator.state()), integrator.hamiltonian_J(),
              1e-6 * integrator.hamiltonian_J());
}

// The paper tower's free decay over the paper's grid: H(t) within 1e-6 of H0 of the exact modal solution at
// every grid point, and the energy account closed to 1e-6 of H0.
void expect_paper_decay_within_h0_tolerance(PlantIntegrator& integrator, const t::ModalReference& reference) {
  const double h0 = integrator.hamiltonian_J();
  for (int k = 1; k < kPaperGridPoints; ++k) {
    const double time = kPaperHorizonS * k / (kPaperGridPoints - 1);
    integrator.advance_to(time);
    ASSERT_NEAR(integrator.hamiltonian_J(), reference.hamiltonian(time), kEnergyTolerance * h0) << "t = " << time;
  }
  EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * h0);
}

// With the default tolerances (those of the plant_sim process) H(t) is right to 1e-6 of H(0) and the energy
// account closes to 1e-6 of H(0).
TEST(Integrator, PaperTowerDecayWithDefaultTolerances) {
  const auto model = hil::model::load_model(t::paper_building_file());
  const t::ModalReference reference(model);
  PlantIntegrator integrator(model);
  expect_paper_decay_within_h0_tolerance(integrator, reference);
}

// The model library's implicit midpoint rule with a fine step as a second, independent reference. The
// midpoint rule is A- but not L-stable: the overdamped stiff modes (decay rates up to beta w_max^2) do not die
// out in it but flip sign each step, so it agrees with the exact solution to about 1e-6 of H(0), not of H(t).
TEST(Integrator, PaperTowerDecayMatchesFineMidpoint) {
  const auto model = hil::model::load_model(t::paper_building_file());
  constexpr double kFineStepS = 1e-5;
  const auto mid = hil::model::discretise_midpoint(model, kFineStepS);
  PlantIntegrator integrator(model);
  Eigen::VectorXd x = model.x0;
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model.n_inputs());
  const int steps_per_sample = static_cast<int>(std::lround(0.01 / kFineStepS));
  for (int k = 1; k <= 100; ++k) {
    for (int i = 0; i < steps_per_sample; ++i) x = mid.step(x, u);
    integrator.advance_to(0.01 * k);
    const double h_mid = hil::model::hamiltonian(model, x);
    ASSERT_NEAR(integrator.hamiltonian_J(), h_mid, kEnergyTolerance * integrator.initial_hamiltonian_J())
        << "t = " << 0.01 * k;
  }
}

}  // namespace

namespace {
// The fast modal-exact method against CVODES on the paper tower, forces changing every 10 ms, plus a gust.
TEST(Integrator, ModalExactMethodAgreesWithCvodes) {
  const auto model = hil::model::load_model(t::paper_building_file());
  hil::plant::GustOptions gust;
  gust.nodes = {25, 28};
  auto load = std::make_shared<hil::plant::GustLoad>(model, gust);
  IntegratorOptions exact_options;
  exact_options.method = hil::plant::Method::kModalExact;
  for (bool with_gust : {false, true}) {
    SCOPED_TRACE(with_gust ? "with gust" : "no external load");
    std::vector<std::shared_ptr<const hil::plant::ExternalLoad>> loads;
    if (with_gust) loads.push_back(load);
    PlantIntegrator cvodes(model, {}, loads), exact(model, exact_options, loads);
    const double h0 = cvodes.hamiltonian_J();
    constexpr double kSensorStepS = 1e-3;
    for (int k = 0; k < 300; ++k) {
      if (k % 10 == 0) {
        Eigen::VectorXd u(model.n_inputs());
        for (int i = 0; i < u.size(); ++i) u[i] = 5e4 * std::sin(0.7 * i + 0.05 * k);
        cvodes.set_forces(u);
        exact.set_forces(u);
      }
      cvodes.advance_to((k + 1) * kSensorStepS);
      exact.advance_to((k + 1) * kSensorStepS);
    }
    // The held gust is second-order accurate in the sensor step; without loads both are exact to tolerance.
    const double tolerance = (with_gust ? 1e-5 : 1e-6) * h0;
    EXPECT_NEAR(exact.hamiltonian_J(), cvodes.hamiltonian_J(), tolerance);
    EXPECT_NEAR(exact.supplied_J(), cvodes.supplied_J(), tolerance);
    EXPECT_NEAR(exact.dissipated_J(), cvodes.dissipated_J(), tolerance);
    EXPECT_NEAR(exact.external_J(), cvodes.external_J(), tolerance);
    EXPECT_LT(std::abs(exact.energy_residual_J()), 1e-9 * h0);
    EXPECT_LT(std::abs(cvodes.energy_residual_J()), kEnergyTolerance * h0);
    const Eigen::VectorXd xe = exact.state(), xc = cvodes.state();
    EXPECT_LT((xe - xc).norm(), 1e-5 * xc.norm());
  }
  // And the uncontrolled decay against the exact modal reference.
  const t::ModalReference reference(model);
  PlantIntegrator exact(model, exact_options);
  for (int k = 1; k < kPaperGridPoints; ++k) {
    const double time = kPaperHorizonS * k / (kPaperGridPoints - 1);
    exact.advance_to(time);
    const double h_ref = reference.hamiltonian(time);
    ASSERT_NEAR(exact.hamiltonian_J(), h_ref, kHRelTolerance * h_ref) << "t = " << time;
  }
}
}  // namespace

namespace {
// The fast configuration (interpolated outputs, compiled kernels, block-diagonal solver) against the old one
// (a stop at every output time, SUNDIALS' own serial vector and band solver) and against the exact solution,
// and ARKODE against both: the paper tower with forces changing every 10 ms and outputs every 1 ms.
struct ForcedRun {
  std::vector<double> h;                 // H at every 1 ms output
  std::vector<Eigen::VectorXd> outputs;  // C x at every 1 ms output
  Eigen::VectorXd x;
  double supplied = 0, dissipated = 0, residual = 0, h0 = 0;
  long restarts = 0;
};

ForcedRun run_forced(const hil::model::PhModel& model, const IntegratorOptions& options, bool hold) {
  PlantIntegrator integrator(model, options);
  const int out = integrator.prepare_output(model.C);
  ForcedRun r;
  r.h0 = integrator.hamiltonian_J();
  constexpr double kOutputS = 1e-3;
  for (int k = 0; k < 300; ++k) {
    if (k % 10 == 0) {
      Eigen::VectorXd u(model.n_inputs());
      for (int i = 0; i < u.size(); ++i) u[i] = 5e4 * std::sin(0.7 * i + 0.05 * k);
      integrator.set_forces(u);
      if (hold) integrator.hold_forces_until((k + 10) * kOutputS);
    }
    integrator.advance_to((k + 1) * kOutputS);
    r.h.push_back(integrator.hamiltonian_J());
    r.outputs.push_back(integrator.output(out));
  }
  r.x = integrator.state();
  r.supplied = integrator.supplied_J();
  r.dissipated = integrator.dissipated_J();
  r.residual = integrator.energy_residual_J();
  r.restarts = integrator.stats().restarts;
  return r;
}

TEST(Integrator, FastConfigurationsAgreeWithTheLegacyOneAndCloseTheAccount) {
  const auto model = hil::model::load_model(t::paper_building_file());
  IntegratorOptions legacy;
  legacy.relative_tolerance = 1e-10;
  legacy.absolute_tolerance_fraction = 1e-12;
  legacy.interpolate_outputs = false;
  legacy.fast_kernels = false;
  const ForcedRun ref = run_forced(model, legacy, /*hold=*/false);
  IntegratorOptions arkode;
  arkode.method = hil::plant::Method::kArkode;
  arkode.max_order = 5;
  IntegratorOptions fast_no_interp;
  fast_no_interp.interpolate_outputs = false;
  const std::vector<std::pair<std::string, IntegratorOptions>> configs = {
      {"cvodes default", IntegratorOptions{}}, {"cvodes, stop at every output", fast_no_interp}, {"arkode", arkode}};
  for (const auto& [name, options] : configs) {
    SCOPED_TRACE(name);
    const ForcedRun r = run_forced(model, options, /*hold=*/true);
    EXPECT_EQ(r.restarts, 30);
    EXPECT_LT(std::abs(r.residual), kEnergyTolerance * r.h0) << "energy account";
    EXPECT_NEAR(r.supplied, ref.supplied, kEnergyTolerance * r.h0);
    EXPECT_NEAR(r.dissipated, ref.dissipated, kEnergyTolerance * r.h0);
    double worst_h = 0.0, worst_y = 0.0, scale_y = 0.0;
    for (size_t k = 0; k < ref.h.size(); ++k) {
      worst_h = std::max(worst_h, std::abs(r.h[k] - ref.h[k]));
      worst_y = std::max(worst_y, (r.outputs[k] - ref.outputs[k]).lpNorm<Eigen::Infinity>());
      scale_y = std::max(scale_y, ref.outputs[k].lpNorm<Eigen::Infinity>());
    }
    // H at every output, interpolated ones included, to 1e-6 of H0; the sensor outputs to 1e-5 of their range.
    EXPECT_LT(worst_h, kEnergyTolerance * r.h0);
    EXPECT_LT(worst_y, 1e-5 * scale_y);
    EXPECT_LT((r.x - ref.x).norm(), 1e-5 * ref.x.norm());
  }
}

TEST(Integrator, ArkodeDecayOfThePaperTowerMatchesTheExactSolution) {
  const auto model = hil::model::load_model(t::paper_building_file());
  const t::ModalReference reference(model);
  IntegratorOptions arkode;
  arkode.method = hil::plant::Method::kArkode;
  PlantIntegrator integrator(model, arkode);
  expect_paper_decay_within_h0_tolerance(integrator, reference);
  EXPECT_GT(integrator.stats().steps, 0);
  // ARKODE needs modal coordinates.
  IntegratorOptions physical = arkode;
  physical.coordinates = Coordinates::kPhysical;
  EXPECT_THROW(PlantIntegrator(model, physical), std::invalid_argument);
}

// A force change inside a promised hold (the promise broken) is still integrated correctly: a restart from the
// interpolated state, the same as without the promise up to the tolerance.
TEST(Integrator, ForceChangeInsideAHoldIsStillExact) {
  const auto model = t::chain_model(6, 3);
  const Eigen::MatrixXd A = model.A();
  PlantIntegrator integrator(model, chain_forced_options());
  Eigen::VectorXd x = model.x0;
  integrator.hold_forces_until(1.0);
  for (int k = 0; k < 50; ++k) {
    Eigen::VectorXd u(3);
    u << 700.0 * std::sin(0.4 * k), -300.0, (k % 3) * 200.0;
    if (k % 5 == 0) integrator.set_forces(u);
    else u = integrator.forces_N();
    integrator.advance_to((k + 1) * 0.01);
    x = t::exact_step(A, model.B, x, u, 0.01);
    ASSERT_LT((integrator.state() - x).norm(), 1e-6 * (x.norm() + model.x0.norm())) << "step " << k;
  }
  EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * integrator.initial_hamiltonian_J());
}
}  // namespace

namespace {
// plant_sim/fast_kernels.hpp: the compiled vector operations equal SUNDIALS' serial ones, and the block-diagonal
// solver solves its matrices exactly and refuses any other.
// The modal path's state() (one pass over Phi, p = M q' with the sparse M, or (M Phi) v for a dense M) and
// output() (only the rows of C T that read v times v and those that read eta times eta) give C x and x of the
// dense products to round-off: a random state is set by reset() (z = T^-1 x) and read back. The paper tower
// (sparse M; strokes, stroke rates, displacements, velocities: every row reads either p or q) and a chain with
// a dense mass matrix and an output row that reads both.
void expect_state_and_outputs_read_back(const hil::model::PhModel& model, const Eigen::MatrixXd& C) {
  PlantIntegrator modal(model);  // kAuto: modal
  PlantIntegrator physical(model, [] { IntegratorOptions o; o.coordinates = Coordinates::kPhysical; return o; }());
  ASSERT_EQ(modal.coordinates(), Coordinates::kModal);
  const int out_modal = modal.prepare_output(C), out_physical = physical.prepare_output(C);
  std::srand(7);
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::VectorXd x = Eigen::VectorXd::Random(model.n_state()).cwiseProduct(
        Eigen::VectorXd::LinSpaced(model.n_state(), 1.0, 1e-3));  // entries of several magnitudes
    modal.reset(x);
    physical.reset(x);
    const Eigen::VectorXd got = modal.state();
    EXPECT_LT((got - x).norm(), 1e-12 * x.norm()) << model.name << " trial " << trial;
    Eigen::VectorXd into = Eigen::VectorXd::Constant(3, 99.0);  // wrong size: resized
    modal.state(into);
    EXPECT_EQ(into, got);
    const Eigen::VectorXd y_ref = C * x;                        // the dense product in physical coordinates
    const Eigen::VectorXd y_modal = modal.output(out_modal);
    const double scale = (C.cwiseAbs() * x.cwiseAbs()).maxCoeff();
    ASSERT_EQ(y_modal.size(), C.rows());
    for (int r = 0; r < C.rows(); ++r)
      EXPECT_NEAR(y_modal[r], y_ref[r], 1e-12 * scale) << model.name << " output row " << r;
    EXPECT_EQ(physical.output(out_physical), y_ref);  // physical coordinates: C z itself, as before
    Eigen::VectorXd y_into;
    modal.output(out_modal, y_into);
    EXPECT_EQ(y_into, y_modal);
  }
  EXPECT_THROW(modal.output(out_modal + 1), std::out_of_range);
}

TEST(Integrator, ModalStateAndOutputsEqualTheDenseProducts) {
  const auto paper = hil::model::load_model(t::paper_building_file());
  ASSERT_EQ(paper.n_sensors(), 72);
  expect_state_and_outputs_read_back(paper, paper.C);

  // To the bit: the sensor outputs equal (C T) z and q equals Phi eta as Eigen computes them (what
  // PlantIntegrator did before it left out the zero halves of C T), with T built as the integrator builds it.
  {
    const int nd = paper.n_dof(), n = paper.n_state();
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(paper.K, paper.M);
    const Eigen::MatrixXd Phi = eig.eigenvectors(), MPhi = paper.M * Phi;
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n, n), T_inv = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < nd; ++i) {
      T.col(2 * i).head(nd) = MPhi.col(i);
      T.col(2 * i + 1).tail(nd) = Phi.col(i);
      T_inv.row(2 * i).head(nd) = Phi.col(i).transpose();
      T_inv.row(2 * i + 1).tail(nd) = MPhi.col(i).transpose();
    }
    const Eigen::MatrixXd CT = paper.C * T;
    PlantIntegrator integrator(paper);
    const int out = integrator.prepare_output(paper.C);
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::VectorXd x = trial == 0 ? paper.x0 : Eigen::VectorXd(Eigen::VectorXd::Random(n));
      integrator.reset(x);
      const Eigen::VectorXd z = T_inv * x;
      const Eigen::VectorXd y_dense = CT * z;
      EXPECT_TRUE(integrator.output(out) == y_dense) << "trial " << trial << ": max difference "
                                                      << (integrator.output(out) - y_dense).cwiseAbs().maxCoeff();
      Eigen::VectorXd eta(nd);
      for (int i = 0; i < nd; ++i) eta[i] = z[2 * i + 1];
      const Eigen::VectorXd q_dense = Phi * eta;
      EXPECT_TRUE(integrator.state().tail(nd) == q_dense) << "trial " << trial;
    }
  }

  // A chain whose mass matrix is dense (M = S^T M0 S for a dense S keeps Rayleigh damping classical), so
  // state() takes (M Phi) v; C: the chain's tip displacement and velocity and a row reading p and q at once.
  auto chain = t::chain_model(8, 3);
  const int n = chain.n_dof();
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(n, n) + 0.05 * Eigen::MatrixXd::Ones(n, n);
  const Eigen::MatrixXd M = S.transpose() * chain.M * S, K = S.transpose() * chain.K * S;
  auto dense = hil::model::make_ph_model(M, 0.05 * M + 0.005 * K, K, S.transpose() * chain.Fu);
  dense.name = "dense-mass chain";
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(3, 2 * n);
  C(0, 2 * n - 1) = 1.0;
  C.row(1).head(n) = M.llt().solve(Eigen::MatrixXd::Identity(n, n)).row(n - 1);
  C(2, 0) = 0.5;
  C(2, n + 1) = 2.0;
  expect_state_and_outputs_read_back(dense, C);
}

TEST(FastKernels, VectorOperationsMatchTheSerialOnes) {
  SUNContext ctx = nullptr;
  ASSERT_EQ(SUNContext_Create(nullptr, &ctx), 0);
  constexpr int kN = 37;
  N_Vector a = N_VNew_Serial(kN, ctx), b = N_VNew_Serial(kN, ctx), fast = N_VNew_Serial(kN, ctx);
  hil::plant::use_fast_serial_ops(fast);
  N_Vector fa = N_VClone(fast), fb = N_VClone(fast), fz = N_VClone(fast), z = N_VClone(a);
  for (int i = 0; i < kN; ++i) {
    NV_Ith_S(a, i) = NV_Ith_S(fa, i) = std::sin(1.3 * i) + 0.1;
    NV_Ith_S(b, i) = NV_Ith_S(fb, i) = 0.5 + std::cos(0.7 * i) * std::cos(0.7 * i);
  }
  auto same = [&](const char* what) {
    for (int i = 0; i < kN; ++i) ASSERT_NEAR(NV_Ith_S(z, i), NV_Ith_S(fz, i), 1e-15 * (1 + std::abs(NV_Ith_S(z, i)))) << what << " " << i;
  };
  N_VLinearSum(0.3, a, -1.7, b, z), N_VLinearSum(0.3, fa, -1.7, fb, fz), same("linear sum");
  N_VScale(2.5, a, z), N_VScale(2.5, fa, fz), same("scale");
  N_VProd(a, b, z), N_VProd(fa, fb, fz), same("prod");
  N_VDiv(a, b, z), N_VDiv(fa, fb, fz), same("div");
  N_VAbs(a, z), N_VAbs(fa, fz), same("abs");
  N_VInv(b, z), N_VInv(fb, fz), same("inv");
  N_VAddConst(a, 0.25, z), N_VAddConst(fa, 0.25, fz), same("add const");
  N_VCompare(0.5, a, z), N_VCompare(0.5, fa, fz), same("compare");
  EXPECT_NEAR(N_VDotProd(a, b), N_VDotProd(fa, fb), 1e-13);
  EXPECT_NEAR(N_VWrmsNorm(a, b), N_VWrmsNorm(fa, fb), 1e-14);
  EXPECT_EQ(N_VMaxNorm(a), N_VMaxNorm(fa));
  double c[3] = {0.5, -2.0, 1.25};
  N_Vector X[3] = {z, a, b}, FX[3] = {fz, fa, fb};
  N_VConst(1.0, z), N_VConst(1.0, fz);
  N_VLinearCombination(3, c, X, z), N_VLinearCombination(3, c, FX, fz), same("linear combination (z = X[0])");
  N_Vector Y[2] = {z, z}, FY[2] = {fz, fz};
  N_VScaleAddMulti(2, c, a, Y, Y), N_VScaleAddMulti(2, c, fa, FY, FY), same("scale add multi");
  for (N_Vector v : {a, b, fast, fa, fb, fz, z}) N_VDestroy(v);
  SUNContext_Free(&ctx);
}

TEST(FastKernels, BlockDiagonalSolverSolvesItsMatricesAndRefusesOthers) {
  SUNContext ctx = nullptr;
  ASSERT_EQ(SUNContext_Create(nullptr, &ctx), 0);
  constexpr int kBlocks = 4, kN = 2 * kBlocks + 3;
  N_Vector x = N_VNew_Serial(kN, ctx), rhs = N_VNew_Serial(kN, ctx);
  SUNMatrix A = SUNBandMatrix(kN, 1, 1, ctx);
  SUNMatZero(A);
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(kN, kN);
  for (int b = 0; b < kBlocks; ++b) {
    const int r = 2 * b;
    const double e[4] = {2.0 + b, 0.3 * b + 0.1, -0.7, 1.0 + 0.1 * b};
    SM_ELEMENT_B(A, r, r) = dense(r, r) = e[0];
    SM_ELEMENT_B(A, r, r + 1) = dense(r, r + 1) = e[1];
    SM_ELEMENT_B(A, r + 1, r) = dense(r + 1, r) = e[2];
    SM_ELEMENT_B(A, r + 1, r + 1) = dense(r + 1, r + 1) = e[3];
  }
  for (int k = 2 * kBlocks; k < kN; ++k) SM_ELEMENT_B(A, k, k) = dense(k, k) = 1.5 + k;
  Eigen::VectorXd b(kN);
  for (int i = 0; i < kN; ++i) b[i] = NV_Ith_S(rhs, i) = std::cos(0.9 * i);
  SUNLinearSolver S = hil::plant::make_block_diagonal_solver(x, kBlocks, ctx);
  ASSERT_NE(S, nullptr);
  EXPECT_EQ(SUNLinSolGetType(S), SUNLINEARSOLVER_DIRECT);
  ASSERT_EQ(SUNLinSolInitialize(S), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSetup(S, A), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSolve(S, A, x, rhs, 0.0), SUNLS_SUCCESS);
  const Eigen::VectorXd expected = dense.lu().solve(b);
  for (int i = 0; i < kN; ++i) EXPECT_NEAR(NV_Ith_S(x, i), expected[i], 1e-14 * (1 + std::abs(expected[i])));
  SM_ELEMENT_B(A, 2, 1) = 0.5;  // couples block 0 and block 1: not a matrix for this solver
  EXPECT_LT(SUNLinSolSetup(S, A), 0);
  SM_ELEMENT_B(A, 2, 1) = 0.0;
  SM_ELEMENT_B(A, 0, 0) = 0.0;
  SM_ELEMENT_B(A, 0, 1) = 0.0;  // singular block: recoverable failure
  EXPECT_GT(SUNLinSolSetup(S, A), 0);
  SUNLinSolFree(S);
  SUNMatDestroy(A);
  N_VDestroy(x);
  N_VDestroy(rhs);
  SUNContext_Free(&ctx);
}
}  // namespace
