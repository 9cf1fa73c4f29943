// The estimator process over real DDS: it lists its topics (never plant/truth), and, fed simulated sensor
// frames of the paper tower on its own domain with no plant/truth writer anywhere, it publishes
// estimator/state at the control rate with the full state, close to the simulated truth.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <thread>

#include "estimator/simulation.hpp"
#include "idl/dds.hpp"
#include "model/building.hpp"
#include "model/model_identity.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
using hil::test::ChildProcess;

std::string estimator_bin() { return hil::test::bin_dir() + "/estimator"; }
std::string paper_building() { return hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml"; }

TEST(EstimatorProcess, ListsItsTopicsAndNeverPlantTruth) {
  ChildProcess p({estimator_bin(), "--list-topics"});
  ASSERT_EQ(p.wait(30s), 0) << p.output();
  const std::string out = p.output();
  EXPECT_NE(out.find("subscribes plant/sensors"), std::string::npos) << out;
  EXPECT_NE(out.find("subscribes actuators/state"), std::string::npos) << out;
  EXPECT_NE(out.find("publishes estimator/state"), std::string::npos) << out;
  EXPECT_NE(out.find("publishes system/health"), std::string::npos) << out;
  EXPECT_EQ(out.find("plant/truth"), std::string::npos) << out;
}

TEST(EstimatorProcess, EstimatesFromSensorFramesWithoutPlantTruth) {
  const int domain = hil::test::unique_domain_id();
  const auto model = hil::model::load_model(paper_building());
  hil::estimator::SimulationOptions so;
  so.duration_s = 0.3;
  so.seed = 4;
  const auto run = hil::estimator::simulate_sensors(model, model.x0, so);

  ChildProcess p({estimator_bin(), "--building", paper_building(), "--method", "mhe", "--duration-s", "0.3"},
                 {{"HIL_DOMAIN_ID", std::to_string(domain)}});
  hil::dds::ParticipantOptions po;
  po.domain_id = domain;
  hil::dds::Participant participant("estimator_process_test", po);
  hil::dds::Writer<hil::msg::SensorFrame> sensors(participant, hil::dds::topics::kSensors);
  hil::dds::Reader<hil::msg::StateEstimate> estimates(participant, hil::dds::topics::kEstimate);
  ASSERT_TRUE(sensors.wait_for_readers(1, 60000ms)) << p.output();
  ASSERT_TRUE(estimates.wait_for_writers(1, 60000ms)) << p.output();

  std::vector<hil::msg::StateEstimate> received;
  hil::msg::StateEstimate e;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    hil::msg::SensorFrame f;
    f.seq(k);
    f.stamp_ns(hil::dds::s_to_stamp(run.t_s[k]));
    f.values(std::vector<double>(run.frames[k].y.data(), run.frames[k].y.data() + run.frames[k].y.size()));
    f.valid(std::vector<bool>(static_cast<size_t>(run.frames[k].y.size()), true));
    ASSERT_TRUE(sensors.write(f));
    std::this_thread::sleep_for(2ms);
    while (estimates.take(e)) received.push_back(e);
  }
  EXPECT_EQ(p.wait(60s), 0) << p.output();
  while (estimates.take(e, 500ms)) received.push_back(e);

  ASSERT_GE(received.size(), 25u) << p.output();  // 31 control ticks in 0.3 s at 100 Hz
  const auto& last = received.back();
  EXPECT_EQ(last.method(), "mhe");
  ASSERT_EQ(last.x().size(), static_cast<size_t>(model.n_state()));
  ASSERT_EQ(last.std_dev().size(), static_cast<size_t>(model.n_state()));
  const auto k = static_cast<size_t>(std::llround(hil::dds::stamp_to_s(last.stamp_ns()) / so.sample_period_s));
  ASSERT_LT(k, run.x_true.size());
  // Top-storey ux (mean over the roof nodes) against the truth at that frame.
  double est = 0.0, truth = 0.0;
  int count = 0;
  for (int i : hil::model::dofs_at_top_level(model)) {
    if (model.dofs[static_cast<size_t>(i)].component != 0) continue;
    est += last.x()[static_cast<size_t>(model.n_dof() + i)];
    truth += run.x_true[k](model.n_dof() + i);
    ++count;
  }
  const double top0 = std::abs(model.x0.segment(model.n_dof(), model.n_dof()).maxCoeff());
  EXPECT_LT(std::abs(est - truth) / count, 0.01 * top0) << "estimate " << est / count << " truth " << truth / count;
}

// Bad input over DDS: a malformed sensor frame is rejected with a health event naming the field (and the
// estimator keeps running); a model/info of a different model makes it stop with exit code 3 and a fatal
// health event that says what differs.
TEST(EstimatorProcess, RejectsBadFramesAndStopsOnAModelMismatch) {
  const int domain = hil::test::unique_domain_id();
  const auto model = hil::model::load_model(paper_building());
  ChildProcess p({estimator_bin(), "--building", paper_building(), "--method", "kf"},
                 {{"HIL_DOMAIN_ID", std::to_string(domain)}});
  hil::dds::ParticipantOptions po;
  po.domain_id = domain;
  hil::dds::Participant participant("estimator_process_test", po);
  hil::dds::Writer<hil::msg::SensorFrame> sensors(participant, hil::dds::topics::kSensors);
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);
  ASSERT_TRUE(sensors.wait_for_readers(1, 60000ms)) << p.output();
  ASSERT_TRUE(health.wait_for_writers(1, 60000ms)) << p.output();

  const auto wait_event = [&](uint32_t code) -> std::optional<hil::msg::HealthEvent> {
    hil::msg::HealthEvent e;
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < deadline)
      if (health.take(e, 200ms) && e.source() == "estimator" && e.code() == code) return e;
    return std::nullopt;
  };
  hil::msg::SensorFrame bad;
  bad.seq(0);
  bad.values({1.0, 2.0, 3.0});  // 3 values, the model has 72 sensors
  ASSERT_TRUE(sensors.write(bad));
  const auto rejected = wait_event(6001);
  ASSERT_TRUE(rejected) << p.output();
  EXPECT_EQ(rejected->severity(), hil::msg::SEVERITY_ERROR);
  EXPECT_NE(rejected->text().find("values: length 3, expected " + std::to_string(model.n_sensors())), std::string::npos)
      << rejected->text();
  EXPECT_TRUE(p.running()) << "a bad frame must not stop the estimator\n" << p.output();

  hil::msg::ModelInfo info;
  info.building_name("another tower");
  info.matrix_hash("0123456789abcdef");
  info.n_dof(static_cast<uint32_t>(model.n_dof()));
  info.n_state(static_cast<uint32_t>(model.n_state()));
  info.n_actuators(static_cast<uint32_t>(model.n_inputs()));
  info.n_sensors(static_cast<uint32_t>(model.n_sensors()));
  info.actuator_names(std::vector<std::string>(static_cast<size_t>(model.n_inputs()), "a"));
  info.force_max_N(std::vector<double>(static_cast<size_t>(model.n_inputs()), 1e5));
  info.sensor_names(std::vector<std::string>(static_cast<size_t>(model.n_sensors()), "s"));
  info.control_period_s(0.01);
  info.sensor_period_s(0.001);
  hil::dds::Writer<hil::msg::ModelInfo> w_info(participant, hil::dds::topics::kModelInfo);
  ASSERT_TRUE(w_info.wait_for_readers(1, 60000ms)) << p.output();
  ASSERT_TRUE(w_info.write(info));
  const auto fatal = wait_event(6003);
  ASSERT_TRUE(fatal) << p.output();
  EXPECT_EQ(fatal->severity(), hil::msg::SEVERITY_FATAL);
  EXPECT_NE(fatal->text().find("matrix hash 0123456789abcdef vs " + hil::model::matrix_hash(model)), std::string::npos)
      << fatal->text();
  EXPECT_EQ(p.wait(30s), 3) << p.output();
}

// A (re)started estimator in a running loop, and sensor faults. The mpc "has answered" ticks up to 0.1 s
// (mpc/command samples, transient local like the real ones) when the estimator first sees frames from
// t = 0: it computes those estimates but does not send them again, says it joined (6008) and sends from
// tick 0.11 s on, with seq = control tick. Frames 150-152 have every reading invalid: 6006 at the first,
// 6007 after 100 valid frames. A 1000-sigma spike on one reading at frames 300, 320 and 340: 6005 naming it.
TEST(EstimatorProcess, JoinsARunningLoopAndReportsSensorFaults) {
  const int domain = hil::test::unique_domain_id();
  const auto model = hil::model::load_model(paper_building());
  hil::estimator::SimulationOptions so;
  so.duration_s = 0.4;
  so.seed = 5;
  const auto run = hil::estimator::simulate_sensors(model, model.x0, so);
  constexpr uint64_t kTickNs = 10'000'000;   // 100 Hz control
  constexpr uint64_t kAnsweredTicks = 11;    // 0 .. 0.1 s
  const int spiked = 0;
  const double spike = 1000.0 * model.sensors[spiked].noise_std;

  ChildProcess p({estimator_bin(), "--building", paper_building(), "--method", "mhe",
                  "--max-duration-s", "0.4"},  // the old name of --duration-s, an alias
                 {{"HIL_DOMAIN_ID", std::to_string(domain)}});
  hil::dds::ParticipantOptions po;
  po.domain_id = domain;
  hil::dds::Participant participant("estimator_process_test", po);
  hil::dds::Writer<hil::msg::SensorFrame> sensors(participant, hil::dds::topics::kSensors);
  hil::dds::Writer<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);
  hil::dds::Reader<hil::msg::StateEstimate> estimates(participant, hil::dds::topics::kEstimate);
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);
  ASSERT_TRUE(sensors.wait_for_readers(1, 60000ms)) << p.output();
  ASSERT_TRUE(commands.wait_for_readers(1, 60000ms)) << p.output();
  ASSERT_TRUE(estimates.wait_for_writers(1, 60000ms)) << p.output();
  for (uint64_t k = 0; k < kAnsweredTicks; ++k) {
    hil::msg::ActuatorCommand c;
    c.stamp_ns(k * kTickNs);
    c.seq(k);
    c.force_N(std::vector<double>(static_cast<size_t>(model.n_inputs()), 0.0));
    c.valid_until_ns(k * kTickNs + 2 * kTickNs);
    ASSERT_TRUE(commands.write(c));
  }
  ASSERT_TRUE(commands.wait_for_acknowledgments(10s));

  std::vector<hil::msg::StateEstimate> received;
  std::vector<hil::msg::HealthEvent> events;
  hil::msg::StateEstimate e;
  hil::msg::HealthEvent h;
  const auto drain = [&] {
    while (estimates.take(e)) received.push_back(e);
    while (health.take(h))
      if (h.source() == "estimator") events.push_back(h);
  };
  for (size_t k = 0; k < run.frames.size(); ++k) {
    hil::msg::SensorFrame f;
    f.seq(k);
    f.stamp_ns(hil::dds::s_to_stamp(run.t_s[k]));
    std::vector<double> y(run.frames[k].y.data(), run.frames[k].y.data() + run.frames[k].y.size());
    std::vector<bool> valid(y.size(), true);
    if (k >= 150 && k <= 152) valid.assign(y.size(), false);
    if (k == 300 || k == 320 || k == 340) y[spiked] += spike;
    f.values(y);
    f.valid(valid);
    ASSERT_TRUE(sensors.write(f));
    std::this_thread::sleep_for(2ms);
    drain();
  }
  EXPECT_EQ(p.wait(60s), 0) << p.output();
  std::this_thread::sleep_for(500ms);
  drain();

  ASSERT_FALSE(received.empty()) << p.output();
  EXPECT_EQ(received.front().stamp_ns(), kAnsweredTicks * kTickNs) << "the first estimate not yet answered";
  for (const auto& r : received) {
    EXPECT_GE(r.stamp_ns(), kAnsweredTicks * kTickNs) << "an estimate of an answered tick was sent again";
    EXPECT_EQ(r.seq(), r.stamp_ns() / kTickNs) << "seq is the control tick";
  }
  EXPECT_EQ(received.size(), 41u - kAnsweredTicks) << p.output();  // ticks 0.11 .. 0.40
  const auto first = [&](uint32_t code) -> const hil::msg::HealthEvent* {
    for (const auto& ev : events)
      if (ev.code() == code) return &ev;
    return nullptr;
  };
  const auto* joined = first(6008);
  ASSERT_NE(joined, nullptr) << p.output();
  EXPECT_EQ(joined->stamp_ns(), kAnsweredTicks * kTickNs);
  const auto* invalid = first(6006);
  ASSERT_NE(invalid, nullptr) << p.output();
  EXPECT_EQ(invalid->stamp_ns(), hil::dds::s_to_stamp(run.t_s[150]));
  EXPECT_NE(invalid->text().find("72 of 72 readings invalid"), std::string::npos) << invalid->text();
  const auto* valid_again = first(6007);
  ASSERT_NE(valid_again, nullptr) << p.output();
  EXPECT_EQ(valid_again->stamp_ns(), hil::dds::s_to_stamp(run.t_s[252]));
  const auto* outlier = first(6005);
  ASSERT_NE(outlier, nullptr) << p.output();
  EXPECT_EQ(outlier->stamp_ns(), 30 * kTickNs) << outlier->text();
  EXPECT_NE(outlier->text().find(model.sensors[spiked].name), std::string::npos) << outlier->text();
}

}  // namespace
