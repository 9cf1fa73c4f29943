// The checks of received DDS samples (idl/sample_checks.hpp): what is accepted, what is rejected and how the
// reason reads; and that the fuzz corpus's valid seeds decode with the generated types and pass.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "idl/hil_typesPubSubTypes.h"
#include "idl/safe_type.hpp"
#include "idl/sample_checks.hpp"

namespace {
using namespace hil::dds;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

hil::msg::ActuatorCommand command(std::vector<double> f, uint64_t stamp = 10, uint64_t until = 30) {
  hil::msg::ActuatorCommand c;
  c.stamp_ns(stamp);
  c.force_N(std::move(f));
  c.valid_until_ns(until);
  return c;
}

TEST(SampleChecks, ActuatorCommand) {
  const std::vector<double> lim = {100.0, 200.0};
  EXPECT_FALSE(check_actuator_command(command({100.0, -200.0}), lim));
  EXPECT_FALSE(check_actuator_command(command({100.5, 0.0}), lim, 0.01));  // within the tolerance
  auto e = check_actuator_command(command({0.0, 200.1}), lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("force_N[1] = 200.1"), std::string::npos) << *e;
  e = check_actuator_command(command({0.0}), lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("length 1, expected 2"), std::string::npos) << *e;
  e = check_actuator_command(command({kNaN, 0.0}), lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("not finite"), std::string::npos) << *e;
  e = check_actuator_command(command({0.0, 0.0}, 50, 10), lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("valid_until_ns"), std::string::npos) << *e;
}

TEST(SampleChecks, ActuatorCommandPlan) {
  const std::vector<double> lim = {100.0, 200.0};
  auto c = command({1.0, 2.0});
  c.plan_force_N({3.0, 4.0, 5.0, -200.0});  // two rows
  c.plan_step_ns(10);
  EXPECT_FALSE(check_actuator_command(c, lim));
  c.plan_force_N({3.0, 4.0, 5.0});  // not whole rows
  auto e = check_actuator_command(c, lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("not a multiple of force_N's 2"), std::string::npos) << *e;
  c.plan_force_N({3.0, 4.0, 5.0, 200.5});  // row 1 beyond the limit
  e = check_actuator_command(c, lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("plan_force_N row 1: force_N[1] = 200.5"), std::string::npos) << *e;
  c.plan_force_N({3.0, kNaN});
  e = check_actuator_command(c, lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("row 0"), std::string::npos) << *e;
  c.plan_force_N({3.0, 4.0});
  c.plan_step_ns(0);
  e = check_actuator_command(c, lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("plan_step_ns is 0"), std::string::npos) << *e;
  c.plan_force_N({});
  c.plan_step_ns(10);  // a step without a plan
  EXPECT_TRUE(check_actuator_command(c, lim));
  c.plan_force_N(std::vector<double>(2 * (kMaxPlanRows + 1), 0.0));
  e = check_actuator_command(c, lim);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("more than"), std::string::npos) << *e;
}

TEST(SampleChecks, CommandInputAt) {
  // No plan: force_N up to and including valid_until, then expired (command_expired's rule).
  EXPECT_EQ(command_input_at(100, 120, 0, 0, 120), std::size_t{0});
  EXPECT_FALSE(command_input_at(100, 120, 0, 0, 121));
  EXPECT_FALSE(command_input_at(100, 120, 10, 0, 121));
  // Two planned rows, step 10, valid_until = stamp + 2 steps: force_N over (.., 110], row 0 over (110, 120],
  // row 1 over (120, 130] and, as force_N without a plan, one more step: in force up to 140.
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 90), std::size_t{0});  // before the stamp (a clock behind)
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 110), std::size_t{0});
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 111), std::size_t{1});
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 120), std::size_t{1});
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 125), std::size_t{2});
  EXPECT_EQ(command_input_at(100, 120, 10, 2, 140), std::size_t{2});
  EXPECT_FALSE(command_input_at(100, 120, 10, 2, 141));
  // Fields a fuzzer sends: no overflow past the end of the clock.
  EXPECT_EQ(command_input_at(0, UINT64_MAX - 5, UINT64_MAX / 2, 3, UINT64_MAX), std::size_t{2});
}

TEST(SampleChecks, ActuatorState) {
  hil::msg::ActuatorState s;
  s.force_N({1.0, 2.0});
  s.stroke_m({0.0, 0.0});
  s.status({1, 0x40 | 3});
  EXPECT_FALSE(check_actuator_state(s, 2));
  EXPECT_TRUE(check_actuator_state(s, 3));
  s.status({1, 5});  // device state 5 does not exist
  ASSERT_TRUE(check_actuator_state(s, 2));
  EXPECT_NE(check_actuator_state(s, 2)->find("status[1]"), std::string::npos);
  s.status({0x08, 1});  // not carried, but with a force (1 N): invalid (a not-carried entry is 0 N)
  EXPECT_TRUE(check_actuator_state(s, 2));
  s.status({1, 1});
  s.stroke_m({0.0, INFINITY});
  EXPECT_TRUE(check_actuator_state(s, 2));
}

TEST(SampleChecks, StateEstimateAndSensorFrame) {
  hil::msg::StateEstimate x;
  x.x({1.0, 2.0});
  EXPECT_FALSE(check_state_estimate(x, 2));  // std_dev may be empty
  x.std_dev({0.1, -0.1});
  EXPECT_TRUE(check_state_estimate(x, 2));
  x.std_dev({0.1, 0.1});
  x.x({1.0, kNaN});
  EXPECT_TRUE(check_state_estimate(x, 2));

  hil::msg::SensorFrame f;
  f.values({1.0, kNaN});
  f.valid({true, false});  // a NaN flagged invalid is a missing sample, not a bad frame
  EXPECT_FALSE(check_sensor_frame(f, 2));
  f.valid({true, true});
  EXPECT_TRUE(check_sensor_frame(f, 2));
  f.valid({});
  EXPECT_TRUE(check_sensor_frame(f, 2));
  f.values({1.0, 2.0});
  EXPECT_FALSE(check_sensor_frame(f, 2));
  EXPECT_TRUE(check_sensor_frame(f, 3));
}

TEST(SampleChecks, ModelInfoAndFault) {
  hil::msg::ModelInfo m;
  m.n_dof(2);
  m.n_state(4);
  m.n_actuators(1);
  m.actuator_names({"a"});
  m.force_max_N({1e5});
  m.control_period_s(0.01);
  m.sensor_period_s(0.001);
  EXPECT_FALSE(check_model_info(m));
  m.force_max_N({0.0});
  EXPECT_TRUE(check_model_info(m));
  m.force_max_N({1e5});
  m.n_state(5);
  EXPECT_TRUE(check_model_info(m));

  m.n_state(4);
  m.building_name("tower");
  m.matrix_hash("00000000deadbeef");
  EXPECT_FALSE(check_model_info_matches(m, "00000000deadbeef", 4, 1));
  EXPECT_FALSE(check_model_info_matches(m, "00000000deadbeef", 4, 1, 0));
  auto why = check_model_info_matches(m, "00000000cafef00d", 4, 1);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("matrix hash 00000000deadbeef vs 00000000cafef00d"), std::string::npos) << *why;
  EXPECT_NE(why->find("same building file"), std::string::npos) << *why;
  why = check_model_info_matches(m, "00000000deadbeef", 6, 1);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("n_state 4 vs 6"), std::string::npos) << *why;
  EXPECT_TRUE(check_model_info_matches(m, "00000000deadbeef", 4, 1, 3));  // sensors counted when asked

  hil::msg::FaultCommand fc;
  fc.target("cylinder_sim");
  fc.kind("stuck");
  fc.duration_s(0.5);
  EXPECT_FALSE(check_fault_command(fc));
  fc.duration_s(-1.0);
  EXPECT_TRUE(check_fault_command(fc));
  fc.duration_s(0.5);
  fc.target("");
  EXPECT_TRUE(check_fault_command(fc));
  fc.target(std::string("cyl\0inder", 9));  // an embedded NUL (found by the fuzzer: lost in a round trip)
  ASSERT_TRUE(check_fault_command(fc));
  EXPECT_NE(check_fault_command(fc)->find("control character"), std::string::npos);
}

// The fuzz corpus's "-valid" seeds (tests/fuzz/make_dds_corpus.py) decode and pass: the hand-written CDR
// matches what the generated types read.
template <typename PubSub, typename T>
T decode(const std::vector<char>& bytes) {
  hil::dds::SafePubSubType<PubSub> type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(bytes.size() - 1));
  std::memcpy(payload.data, bytes.data() + 1, bytes.size() - 1);
  payload.length = static_cast<uint32_t>(bytes.size() - 1);
  T sample;
  EXPECT_TRUE(type.deserialize(&payload, &sample));
  return sample;
}

TEST(SampleChecks, CorpusValidSeedsDecodeAndPass) {
  const auto dir = std::filesystem::path(HIL_SOURCE_DIR_FOR_TESTS) / "tests/fuzz/corpus/dds_sample";
  const std::vector<double> lim(28, 1e5);
  int seen = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.path().filename().string().ends_with("-valid.cdr")) continue;
    std::ifstream in(e.path(), std::ios::binary);
    const std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(b.size(), 5u);
    std::optional<std::string> why;
    switch (b[0]) {
      case 0: why = check_actuator_command(decode<hil::msg::ActuatorCommandPubSubType, hil::msg::ActuatorCommand>(b), lim); break;
      case 1: why = check_actuator_state(decode<hil::msg::ActuatorStatePubSubType, hil::msg::ActuatorState>(b), 28); break;
      case 2: why = check_state_estimate(decode<hil::msg::StateEstimatePubSubType, hil::msg::StateEstimate>(b), 304); break;
      case 3: why = check_sensor_frame(decode<hil::msg::SensorFramePubSubType, hil::msg::SensorFrame>(b), 72); break;
      case 4: why = check_model_info(decode<hil::msg::ModelInfoPubSubType, hil::msg::ModelInfo>(b)); break;
      case 5: why = check_fault_command(decode<hil::msg::FaultCommandPubSubType, hil::msg::FaultCommand>(b)); break;
      default: FAIL() << e.path();
    }
    EXPECT_FALSE(why) << e.path() << ": " << *why;
    ++seen;
  }
  EXPECT_EQ(seen, 7);  // one per type, two of ActuatorCommand (without and with a plan)
}

// A payload with a bad encapsulation header made the generated deserialize throw out of the DataReader
// (BadParamException; found by the fuzzer). Through SafePubSubType it is a rejected payload.
TEST(SampleChecks, BadEncapsulationIsRejectedNotThrown) {
  const unsigned char bytes[] = {0x00, 0x3f, 0x00, 0x00, 0x00, 0x01, 0x00, 0x91, 0x00, 0x00, 0x80};
  eprosima::fastrtps::rtps::SerializedPayload_t payload(sizeof bytes);
  std::memcpy(payload.data, bytes, sizeof bytes);
  payload.length = sizeof bytes;
  hil::msg::ActuatorCommand c;
  hil::msg::ActuatorCommandPubSubType generated;
  EXPECT_ANY_THROW(generated.deserialize(&payload, &c));  // the bug this guards against
  hil::dds::SafePubSubType<hil::msg::ActuatorCommandPubSubType> safe;
  EXPECT_FALSE(safe.deserialize(&payload, &c));
}

}  // namespace
