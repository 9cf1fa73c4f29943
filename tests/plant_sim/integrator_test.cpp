// PlantIntegrator against exact solutions: the uncontrolled decay of the paper tower and of a synthetic chain
// in H(t), forced responses against the matrix exponential, and the energy account closing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "model/building.hpp"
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
    PlantIntegrator integrator(model);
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

// With the default tolerances (those of the plant_sim process) H(t) is right to 1e-6 of H(0) and the energy
// account closes to 1e-6 of H(0).
TEST(Integrator, PaperTowerDecayWithDefaultTolerances) {
  const auto model = hil::model::load_model(t::paper_building_file());
  const t::ModalReference reference(model);
  PlantIntegrator integrator(model);
  const double h0 = integrator.hamiltonian_J();
  for (int k = 1; k < kPaperGridPoints; ++k) {
    const double time = kPaperHorizonS * k / (kPaperGridPoints - 1);
    integrator.advance_to(time);
    ASSERT_NEAR(integrator.hamiltonian_J(), reference.hamiltonian(time), kEnergyTolerance * h0) << "t = " << time;
  }
  EXPECT_LT(std::abs(integrator.energy_residual_J()), kEnergyTolerance * h0);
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
