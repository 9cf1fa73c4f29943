// Continuous excitation (plant_sim/excitation.hpp, plant_sim/load_options.hpp; docs/plant_sim.md,
// "Continuous excitation"): the wind field's spectra and Davenport coherence recovered from a synthesised
// sample, the Kanai-Tajimi / Clough-Penzien ground acceleration's spectrum and envelope, seeded determinism, the
// accelerogram CSV's errors, f = -M r a_g and the energy account with ground motion, the options and
// --forces zero.
#include <unistd.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "plant_sim/excitation.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/load_options.hpp"
#include "tests/plant_sim/test_models.hpp"

namespace {
namespace t = hil::plant::test;
using hil::plant::WindFieldLoad;
using hil::plant::WindFieldOptions;

// A 12-DOF chain dressed as a 6-storey frame: two ground nodes without DOFs (x = 0 and x = 4 m), then per storey
// s = 1..6 a node at x = 0 and one at x = 4 m, z = 3 s m, each with one ux DOF.
hil::model::PhModel frame_model() {
  auto m = t::chain_model(12, 2);
  m.nodes = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, 0, 0)};
  for (int s = 1; s <= 6; ++s) {
    for (double x : {0.0, 4.0}) {
      m.dofs.push_back({static_cast<int>(m.nodes.size()), 0});
      m.nodes.push_back(Eigen::Vector3d(x, 0, 3.0 * s));
    }
  }
  return m;
}

WindFieldOptions small_field() {
  WindFieldOptions o;
  o.n_components = 100;
  o.max_frequency_hz = 5.0;  // df = 0.05 Hz, six heights: period 120 s
  o.seed = 7;
  return o;
}

TEST(WindField, FindsTheWindwardFacadeAndGroupsItByHeight) {
  const auto model = frame_model();
  EXPECT_EQ(hil::plant::windward_facade_nodes(model, 0), (std::vector<int>{3, 5, 7, 9, 11, 13}));
  const WindFieldLoad w(model, small_field());
  ASSERT_EQ(w.heights_m().size(), 6u);
  EXPECT_DOUBLE_EQ(w.heights_m()[0], 3.0);
  EXPECT_DOUBLE_EQ(w.heights_m()[5], 18.0);
  // Power law: U(18 m) = 20 (1.8)^0.16.
  EXPECT_NEAR(w.mean_wind_mps()[5], 20.0 * std::pow(1.8, 0.16), 1e-12);
  EXPECT_EQ(w.pattern().cols(), 6);
  EXPECT_EQ(w.pattern()(0, 0), 1.0);  // node 3 = DOF 0, the lowest storey
  EXPECT_EQ(w.pattern()(1, 0), 0.0);  // node 4 (x = 4 m) is leeward
  // The force per node is the linearised drag rho C_d A U_j u_j'.
  Eigen::VectorXd s(6);
  w.signals(2.5, s);
  const Eigen::VectorXd u = w.velocity_fluctuations_mps(2.5);
  EXPECT_NEAR(s[5], 1.25 * 1.3 * 5.0 * w.mean_wind_mps()[5] * u[5], 1e-9 * std::abs(s[5]));
  auto opts = small_field();
  opts.nodes = {1};
  EXPECT_THROW(WindFieldLoad(model, opts), std::invalid_argument);  // a ground node
  opts.nodes = {99};
  EXPECT_THROW(WindFieldLoad(model, opts), std::invalid_argument);
}

TEST(WindField, SpectraAndDavenportCoherenceAreRecoveredFromASample) {
  const auto model = frame_model();
  const WindFieldLoad w(model, small_field());
  const int n = 6;
  const double T = w.period_s(), dt = 0.05;
  const int M = static_cast<int>(std::lround(T / dt));
  ASSERT_EQ(M, 2400);
  std::vector<Eigen::VectorXd> u(static_cast<size_t>(M));
  for (int i = 0; i < M; ++i) u[static_cast<size_t>(i)] = w.velocity_fluctuations_mps(i * dt);
  // Variance of each height above 0.25 Hz (the sample's variance less its bins below, Parseval) against the
  // integral of its Kaimal spectrum from 0.25 Hz to f_max. (Below, the first band's n frequencies sample the
  // steep low end of the spectrum at points of their own, as the method does: a band of 0.05 Hz holds a
  // large share of the variance there.)
  const double df = 5.0 / 100;
  const int q_lo = static_cast<int>(std::lround(0.25 * T));
  for (int j : {0, 5}) {
    double var = 0.0, low = 0.0, expected = 0.0;
    for (const auto& x : u) var += x[j] * x[j];
    var /= M;
    for (int q = 1; q < q_lo; ++q) {
      std::complex<double> x(0, 0);
      for (int i = 0; i < M; ++i) x += u[static_cast<size_t>(i)][j] * std::polar(1.0, -2.0 * std::numbers::pi * q * i / M);
      low += 2.0 * std::norm(x) / (static_cast<double>(M) * M);
    }
    const int steps = 2000;
    const double h = (5.0 - 0.25) / steps;
    for (int k = 0; k < steps; ++k) expected += w.spectrum(j, 0.25 + (k + 0.5) * h) * h;
    // 7 %: the lowest height has the frequencies l df + df / n only (one per band, near its lower end, where
    // the spectrum is higher); the top height has all n of them and lands within 3 %.
    EXPECT_NEAR(var - low, expected, (j == 0 ? 0.07 : 0.03) * expected) << "height " << j;
  }
  // Band-averaged periodogram over 4 df (4 n bins of 1/T) around f0: G_jk estimated by 2 X_j X_k^* T / M^2.
  auto band = [&](double f0, int a, int b) {
    std::complex<double> sab(0, 0);
    double saa = 0, sbb = 0;
    const int q0 = static_cast<int>(std::lround((f0 - 2 * df) * T));
    for (int q = q0; q < q0 + 4 * n; ++q) {
      std::complex<double> xa(0, 0), xb(0, 0);
      for (int i = 0; i < M; ++i) {
        const std::complex<double> e = std::polar(1.0, -2.0 * std::numbers::pi * q * i / M);
        xa += u[static_cast<size_t>(i)][a] * e;
        xb += u[static_cast<size_t>(i)][b] * e;
      }
      sab += xa * std::conj(xb);
      saa += std::norm(xa);
      sbb += std::norm(xb);
    }
    const double scale = 2.0 * T / (static_cast<double>(M) * M) / (4 * n);
    return std::array<double, 3>{saa * scale, sbb * scale, std::abs(sab) / std::sqrt(saa * sbb)};
  };
  for (double f0 : {0.5, 1.5}) {
    const auto r01 = band(f0, 0, 1), r05 = band(f0, 0, 5);
    EXPECT_NEAR(r01[0], w.spectrum(0, f0), 0.1 * w.spectrum(0, f0)) << f0;
    EXPECT_NEAR(r05[1], w.spectrum(5, f0), 0.1 * w.spectrum(5, f0)) << f0;
    EXPECT_NEAR(r01[2], w.coherence(0, 1, f0), 0.04) << f0;
    EXPECT_NEAR(r05[2], w.coherence(0, 5, f0), 0.04) << f0;
  }
  // Davenport, C_z = 10: neighbours 3 m apart at 0.5 Hz about 0.47, the top and the bottom about 0.02.
  EXPECT_GT(w.coherence(0, 1, 0.5), 0.4);
  EXPECT_LT(w.coherence(0, 5, 0.5), 0.05);
}

TEST(WindField, IsSeeded) {
  const auto model = frame_model();
  auto o = small_field();
  const WindFieldLoad a(model, o), b(model, o);
  o.seed = 8;
  const WindFieldLoad c(model, o);
  EXPECT_EQ(a.velocity_fluctuations_mps(3.21), b.velocity_fluctuations_mps(3.21));
  EXPECT_NE(a.velocity_fluctuations_mps(3.21), c.velocity_fluctuations_mps(3.21));
}

hil::plant::KanaiTajimiOptions small_ground() {
  hil::plant::KanaiTajimiOptions k;
  k.n_components = 200;
  k.max_frequency_hz = 20.0;  // df = 0.1 Hz, period 10 s
  k.rms_mps2 = 1.5;
  k.seed = 3;
  return k;
}

TEST(GroundMotion, KanaiTajimiSpectrumRmsAndEnvelope) {
  const hil::plant::KanaiTajimiGround g(small_ground());
  const int M = 1000;
  const double dt = g.period_s() / M;
  std::vector<double> a(M);
  double ms = 0.0;
  for (int i = 0; i < M; ++i) ms += std::pow(a[static_cast<size_t>(i)] = g.stationary_at(i * dt), 2);
  EXPECT_NEAR(std::sqrt(ms / M), 1.5, 1e-6);
  // The periodogram at the synthesised frequencies is the spectrum.
  for (int k : {5, 25, 60}) {
    std::complex<double> x(0, 0);
    for (int i = 0; i < M; ++i) x += a[static_cast<size_t>(i)] * std::polar(1.0, -2.0 * std::numbers::pi * k * i / M);
    const double est = 2.0 * std::norm(x) * g.period_s() / (static_cast<double>(M) * M);
    EXPECT_NEAR(est, g.spectrum(k * 0.1), 1e-6 * g.spectrum(k * 0.1)) << k;
  }
  // Kanai-Tajimi shape: G(fg) / G(0+) = (1 + 4 zg^2) / (4 zg^2) without the high-pass.
  auto kt_opts = small_ground();
  kt_opts.filter_frequency_hz = 0.0;
  const hil::plant::KanaiTajimiGround kt(kt_opts);
  EXPECT_NEAR(kt.spectrum(2.5) / kt.spectrum(1e-4), (1 + 4 * 0.36) / (4 * 0.36), 1e-6);
  EXPECT_LT(g.spectrum(0.05), 0.01 * kt.spectrum(0.05) * g.spectrum(2.5) / kt.spectrum(2.5));  // the high-pass
  // Trapezoidal envelope.
  auto e_opts = small_ground();
  e_opts.envelope_rise_end_s = 1.0;
  e_opts.envelope_hold_end_s = 3.0;
  e_opts.envelope_end_s = 5.0;
  const hil::plant::KanaiTajimiGround e(e_opts);
  EXPECT_DOUBLE_EQ(e.envelope(0.5), 0.5);
  EXPECT_DOUBLE_EQ(e.envelope(2.0), 1.0);
  EXPECT_DOUBLE_EQ(e.envelope(4.5), 0.25);
  EXPECT_EQ(e.at(6.0), 0.0);
  EXPECT_DOUBLE_EQ(e.at(0.5), 0.5 * g.stationary_at(0.5));
  // Seeded.
  EXPECT_EQ(hil::plant::KanaiTajimiGround(small_ground()).at(1.23), g.at(1.23));
  auto s2 = small_ground();
  s2.seed = 4;
  EXPECT_NE(hil::plant::KanaiTajimiGround(s2).at(1.23), g.at(1.23));
  e_opts.envelope_end_s = 2.0;  // t3 before t2
  EXPECT_THROW(hil::plant::KanaiTajimiGround{e_opts}, std::invalid_argument);
}

std::string temp_csv(const std::string& text) {
  static int counter = 0;
  const std::string path = ::testing::TempDir() + "accelerogram_" + std::to_string(::getpid()) + "_" +
                           std::to_string(counter++) + ".csv";
  std::ofstream(path) << text;
  return path;
}

std::string csv_error(const std::string& text) {
  const std::string path = temp_csv(text);
  try {
    hil::plant::AccelerogramCsv a(path);
  } catch (const std::runtime_error& e) {
    std::remove(path.c_str());
    return e.what();
  }
  std::remove(path.c_str());
  return "";
}

TEST(GroundMotion, AccelerogramCsvIsInterpolatedAndItsErrorsNameFileLineAndReason) {
  const std::string path = temp_csv("# a test record\ntime_s,a_g\n0.0,0\n0.1,2.0\n0.3,-1.0\n");
  const hil::plant::AccelerogramCsv a(path);
  EXPECT_EQ(a.n_samples(), 3);
  EXPECT_DOUBLE_EQ(a.at(0.05), 1.0);
  EXPECT_NEAR(a.at(0.2), 0.5, 1e-12);
  EXPECT_EQ(a.at(-0.1), 0.0);
  EXPECT_EQ(a.at(0.31), 0.0);
  std::remove(path.c_str());
  EXPECT_NE(csv_error("time_s,acc\n0,1\n").find("line 1: the header must be 'time_s,a_g'"), std::string::npos);
  EXPECT_NE(csv_error("time_s,a_g\n0,1\n0.1,abc\n").find("line 3: a_g 'abc' is not a finite number"), std::string::npos);
  EXPECT_NE(csv_error("time_s,a_g\n0,1\n0.1,1,2\n").find("line 3: row has 3 cells"), std::string::npos);
  EXPECT_NE(csv_error("time_s,a_g\n#c\n0.2,1\n0.1,1\n").find("line 4: time_s must increase strictly"), std::string::npos);
  EXPECT_NE(csv_error("time_s,a_g\n").find("no data rows"), std::string::npos);
  EXPECT_NE(csv_error("time_s,a_g\n0,nan\n").find("not a finite number"), std::string::npos);
  const std::string e = csv_error("time_s,a_g\nx,1\n");
  EXPECT_NE(e.find("accelerogram CSV '" + ::testing::TempDir()), std::string::npos) << e;
  EXPECT_THROW(hil::plant::AccelerogramCsv("/nonexistent/record.csv"), std::runtime_error);
}

TEST(GroundMotion, ActsAsMinusMrAgAndItsWorkClosesTheEnergyAccount) {
  const auto model = frame_model();
  auto ground = std::make_shared<hil::plant::KanaiTajimiGround>(small_ground());
  auto load = std::make_shared<hil::plant::GroundMotionLoad>(model, 0, ground);
  const Eigen::VectorXd r = Eigen::VectorXd::Ones(model.n_dof());  // every DOF is a ux
  EXPECT_LT((load->pattern().col(0) + model.M * r).norm(), 1e-12 * (model.M * r).norm());
  Eigen::VectorXd s(1);
  load->signals(0.37, s);
  EXPECT_EQ(s[0], ground->at(0.37));
  EXPECT_THROW(hil::plant::GroundMotionLoad(model, 1, ground), std::invalid_argument);  // no uy DOF
  for (bool rest : {false, true}) {
    hil::plant::PlantIntegrator integrator(model, t::chain_forced_options(), {load});
    if (rest) integrator.reset(Eigen::VectorXd::Zero(model.n_state()));
    integrator.advance_to(1.0);
    const double scale = std::max({integrator.initial_hamiltonian_J(), std::abs(integrator.external_J()),
                                   integrator.dissipated_J()});
    EXPECT_GT(std::abs(integrator.external_J()), 0.01 * scale);
    EXPECT_GT(integrator.dissipated_J(), 0.0);
    EXPECT_LT(std::abs(integrator.energy_residual_J()), 1e-6 * scale) << "from rest: " << rest;
  }
}

class FakeIo final : public hil::plant::PlantIo {
 public:
  void publish_sensors(const hil::msg::SensorFrame&) override {}
  void publish_truth(const hil::msg::PlantTruth&) override {}
  void publish_health(const hil::msg::HealthEvent&) override {}
  bool next_force_input(hil::plant::ForceInput& in, std::chrono::nanoseconds) override {
    in.stamp_ns = 10'000'000;
    in.valid_until_ns = 30'000'000;
    in.force_N = {5.0, -3.0, std::nan("")};
    return true;
  }
  bool next_fault(hil::msg::FaultCommand&) override { return false; }
};

TEST(LoadOptions, ParseBuildTheLoadsAndZeroTheForces) {
  const auto model = frame_model();
  auto parse = [&](std::vector<std::string> args) {
    CLI::App app;
    hil::plant::LoadOptions o;
    hil::plant::add_load_options(app, o);
    std::reverse(args.begin(), args.end());
    app.parse(args);
    return o;
  };
  auto o = parse({"--wind-field", "--wind-components", "20", "--ground", "clough-penzien", "--ground-envelope", "1,2,3",
                  "--ground-components", "50"});
  auto loads = hil::plant::make_loads(model, o, 5);
  ASSERT_EQ(loads.size(), 2u);
  EXPECT_EQ(loads[0]->n_signals(), 6);
  EXPECT_NE(loads[1]->describe().find("Clough-Penzien"), std::string::npos);
  EXPECT_NE(loads[1]->describe().find("envelope 1/2/3 s"), std::string::npos);
  EXPECT_EQ(o.initial_state, "building");
  EXPECT_EQ(o.forces, "input");
  EXPECT_THROW(hil::plant::make_loads(model, parse({"--ground", "csv"}), 1), std::invalid_argument);
  EXPECT_THROW(hil::plant::make_loads(model, parse({"--ground-csv", "a.csv"}), 1), std::invalid_argument);
  EXPECT_THROW(parse({"--forces", "half"}), CLI::ValidationError);
  EXPECT_TRUE(hil::plant::make_loads(model, parse({}), 1).empty());
  FakeIo inner;
  hil::plant::ZeroForcesIo zero(inner);
  hil::plant::ForceInput in;
  ASSERT_TRUE(zero.next_force_input(in, std::chrono::nanoseconds(0)));
  EXPECT_EQ(in.stamp_ns, 10'000'000u);
  EXPECT_EQ(in.valid_until_ns, 30'000'000u);
  EXPECT_EQ(in.force_N, (std::vector<double>{0.0, 0.0, 0.0}));
}

}  // namespace
