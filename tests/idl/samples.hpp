#pragma once
// Deterministic, field-filling samples of every topic type, and a field-by-field comparison, shared by the
// DDS round-trip test and its echo peer.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "idl/hil_types.h"

namespace hil::test {

class SampleFactory {
 public:
  explicit SampleFactory(uint32_t seed) : rng_(seed) {}
  double real() { return std::uniform_real_distribution<double>(-1e6, 1e6)(rng_); }
  uint64_t u64() { return rng_(); }
  uint32_t u32() { return static_cast<uint32_t>(rng_()); }
  std::vector<double> reals(size_t n) { std::vector<double> v(n); for (auto& x : v) x = real(); return v; }
  std::string text(size_t n) { std::string s; for (size_t i = 0; i < n; ++i) s += char('a' + rng_() % 26); return s; }

  hil::msg::ModelInfo model_info() {
    hil::msg::ModelInfo m;
    m.building_name(text(12)); m.building_hash(text(64)); m.matrix_hash(text(64));
    m.n_dof(152); m.n_state(304); m.n_actuators(28); m.n_sensors(u32() % 200);
    m.actuator_names({text(5), text(6), text(7)}); m.force_max_N(reals(28)); m.sensor_names({text(3)});
    m.control_period_s(0.01); m.sensor_period_s(0.001);
    return m;
  }
  hil::msg::SensorFrame sensor_frame() {
    hil::msg::SensorFrame m; m.stamp_ns(u64()); m.seq(u64()); m.values(reals(120));
    std::vector<bool> valid(120); for (size_t i = 0; i < valid.size(); ++i) valid[i] = (rng_() % 3) != 0; m.valid(valid);
    return m;
  }
  hil::msg::PlantTruth plant_truth() {
    hil::msg::PlantTruth m; m.stamp_ns(u64()); m.seq(u64()); m.x(reals(304)); m.hamiltonian_J(real());
    m.supplied_J(real()); m.dissipated_J(real()); m.external_J(real()); m.lateness_s(real());
    return m;
  }
  hil::msg::StateEstimate state_estimate() {
    hil::msg::StateEstimate m; m.stamp_ns(u64()); m.seq(u64()); m.x(reals(304)); m.std_dev(reals(304));
    m.residual(real()); m.solve_us(u32()); m.method("mhe");
    return m;
  }
  hil::msg::ActuatorCommand actuator_command() {
    hil::msg::ActuatorCommand m; m.stamp_ns(u64()); m.seq(u64()); m.force_N(reals(28)); m.valid_until_ns(u64());
    return m;
  }
  hil::msg::ActuatorState actuator_state() {
    hil::msg::ActuatorState m; m.stamp_ns(u64()); m.seq(u64()); m.force_N(reals(28)); m.stroke_m(reals(28));
    std::vector<uint8_t> st(28); for (auto& s : st) s = static_cast<uint8_t>(rng_()); m.status(st);
    return m;
  }
  hil::msg::MpcDiagnostics mpc_diagnostics() {
    hil::msg::MpcDiagnostics m; m.stamp_ns(u64()); m.seq(u64()); m.solve_us(u32()); m.iterations(u32());
    m.cost(real()); m.active_set_size(u32()); m.status(static_cast<uint8_t>(rng_())); m.overrun(true);
    return m;
  }
  hil::msg::HealthEvent health_event() {
    hil::msg::HealthEvent m; m.stamp_ns(u64()); m.source(text(9)); m.severity(hil::msg::SEVERITY_ERROR);
    m.code(u32()); m.text(text(80));
    return m;
  }
  hil::msg::FaultCommand fault_command() {
    hil::msg::FaultCommand m; m.stamp_ns(u64()); m.target(text(8)); m.kind(text(6)); m.parameters(reals(4));
    m.duration_s(real());
    return m;
  }

 private:
  std::mt19937_64 rng_;
};

}  // namespace hil::test
