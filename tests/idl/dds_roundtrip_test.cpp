// Every topic type goes from this process over real DDS (loopback, its own domain) to a second process,
// dds_echo_peer, and back; the echo is compared field by field with what was sent.
#include <gtest/gtest.h>

#include "idl/dds.hpp"
#include "tests/idl/samples.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
using hil::test::ChildProcess;

void expect_same(const hil::msg::ModelInfo& a, const hil::msg::ModelInfo& b) {
  EXPECT_EQ(a.building_name(), b.building_name());
  EXPECT_EQ(a.building_hash(), b.building_hash());
  EXPECT_EQ(a.matrix_hash(), b.matrix_hash());
  EXPECT_EQ(a.n_dof(), b.n_dof());
  EXPECT_EQ(a.n_state(), b.n_state());
  EXPECT_EQ(a.n_actuators(), b.n_actuators());
  EXPECT_EQ(a.n_sensors(), b.n_sensors());
  EXPECT_EQ(a.actuator_names(), b.actuator_names());
  EXPECT_EQ(a.force_max_N(), b.force_max_N());
  EXPECT_EQ(a.sensor_names(), b.sensor_names());
  EXPECT_EQ(a.control_period_s(), b.control_period_s());
  EXPECT_EQ(a.sensor_period_s(), b.sensor_period_s());
}
void expect_same(const hil::msg::SensorFrame& a, const hil::msg::SensorFrame& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.values(), b.values());
  EXPECT_EQ(a.valid(), b.valid());
}
void expect_same(const hil::msg::PlantTruth& a, const hil::msg::PlantTruth& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.x(), b.x());
  EXPECT_EQ(a.hamiltonian_J(), b.hamiltonian_J());
  EXPECT_EQ(a.supplied_J(), b.supplied_J());
  EXPECT_EQ(a.dissipated_J(), b.dissipated_J());
  EXPECT_EQ(a.external_J(), b.external_J());
  EXPECT_EQ(a.lateness_s(), b.lateness_s());
}
void expect_same(const hil::msg::StateEstimate& a, const hil::msg::StateEstimate& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.x(), b.x());
  EXPECT_EQ(a.std_dev(), b.std_dev());
  EXPECT_EQ(a.residual(), b.residual());
  EXPECT_EQ(a.solve_us(), b.solve_us());
  EXPECT_EQ(a.method(), b.method());
}
void expect_same(const hil::msg::ActuatorCommand& a, const hil::msg::ActuatorCommand& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.force_N(), b.force_N());
  EXPECT_EQ(a.valid_until_ns(), b.valid_until_ns());
}
void expect_same(const hil::msg::ActuatorState& a, const hil::msg::ActuatorState& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.force_N(), b.force_N());
  EXPECT_EQ(a.stroke_m(), b.stroke_m());
  EXPECT_EQ(a.status(), b.status());
}
void expect_same(const hil::msg::MpcDiagnostics& a, const hil::msg::MpcDiagnostics& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.seq(), b.seq());
  EXPECT_EQ(a.solve_us(), b.solve_us());
  EXPECT_EQ(a.iterations(), b.iterations());
  EXPECT_EQ(a.cost(), b.cost());
  EXPECT_EQ(a.active_set_size(), b.active_set_size());
  EXPECT_EQ(a.status(), b.status());
  EXPECT_EQ(a.overrun(), b.overrun());
}
void expect_same(const hil::msg::HealthEvent& a, const hil::msg::HealthEvent& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.source(), b.source());
  EXPECT_EQ(a.severity(), b.severity());
  EXPECT_EQ(a.code(), b.code());
  EXPECT_EQ(a.text(), b.text());
}
void expect_same(const hil::msg::FaultCommand& a, const hil::msg::FaultCommand& b) {
  EXPECT_EQ(a.stamp_ns(), b.stamp_ns());
  EXPECT_EQ(a.target(), b.target());
  EXPECT_EQ(a.kind(), b.kind());
  EXPECT_EQ(a.parameters(), b.parameters());
  EXPECT_EQ(a.duration_s(), b.duration_s());
}

constexpr int kCount = 3;

template <class T>
struct Leg {
  Leg(hil::dds::Participant& p, const std::string& type) : name(type), out(p, "test/in/" + type), in(p, "test/out/" + type) {}
  std::string name;
  hil::dds::Writer<T> out;
  hil::dds::Reader<T> in;
  std::vector<T> sent;

  void send(T sample) {
    ASSERT_TRUE(out.wait_for_readers(1, 20s)) << name << ": echo peer never matched";
    ASSERT_TRUE(in.wait_for_writers(1, 20s)) << name << ": echo peer's writer never matched";
    sent.push_back(sample);
    ASSERT_TRUE(out.write(sample)) << name;
  }
  void receive_all() {
    for (const T& expected : sent) {
      T got;
      ASSERT_TRUE(in.take(got, 20s)) << name << ": no echo";
      SCOPED_TRACE(name);
      expect_same(expected, got);
    }
  }
};

TEST(DdsRoundTrip, EveryTypeCrossesTwoProcessesUnchanged) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  ChildProcess peer({hil::test::bin_dir() + "/dds_echo_peer", "--count", std::to_string(kCount), "--timeout-s", "60"},
                    {{"HIL_DOMAIN_ID", std::to_string(domain)}});
  hil::dds::Participant participant("dds_roundtrip_test");
  hil::test::SampleFactory make(20261213);

  Leg<hil::msg::ModelInfo> l1(participant, "ModelInfo");
  Leg<hil::msg::SensorFrame> l2(participant, "SensorFrame");
  Leg<hil::msg::PlantTruth> l3(participant, "PlantTruth");
  Leg<hil::msg::StateEstimate> l4(participant, "StateEstimate");
  Leg<hil::msg::ActuatorCommand> l5(participant, "ActuatorCommand");
  Leg<hil::msg::ActuatorState> l6(participant, "ActuatorState");
  Leg<hil::msg::MpcDiagnostics> l7(participant, "MpcDiagnostics");
  Leg<hil::msg::HealthEvent> l8(participant, "HealthEvent");
  Leg<hil::msg::FaultCommand> l9(participant, "FaultCommand");
  for (int i = 0; i < kCount; ++i) {
    l1.send(make.model_info());
    l2.send(make.sensor_frame());
    l3.send(make.plant_truth());
    l4.send(make.state_estimate());
    l5.send(make.actuator_command());
    l6.send(make.actuator_state());
    l7.send(make.mpc_diagnostics());
    l8.send(make.health_event());
    l9.send(make.fault_command());
  }
  l1.receive_all(); l2.receive_all(); l3.receive_all(); l4.receive_all(); l5.receive_all();
  l6.receive_all(); l7.receive_all(); l8.receive_all(); l9.receive_all();
  EXPECT_EQ(peer.wait(30s), 0) << peer.output();
}

}  // namespace
