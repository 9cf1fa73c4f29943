// The estimator process over real DDS: it lists its topics (never plant/truth), and, fed simulated sensor
// frames of the paper tower on its own domain with no plant/truth writer anywhere, it publishes
// estimator/state at the control rate with the full state, close to the simulated truth.
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "estimator/simulation.hpp"
#include "idl/dds.hpp"
#include "model/building.hpp"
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
  EXPECT_EQ(out.find("plant/truth"), std::string::npos) << out;
}

TEST(EstimatorProcess, EstimatesFromSensorFramesWithoutPlantTruth) {
  const int domain = hil::test::unique_domain_id();
  const auto model = hil::model::load_model(paper_building());
  hil::estimator::SimulationOptions so;
  so.duration_s = 0.3;
  so.seed = 4;
  const auto run = hil::estimator::simulate_sensors(model, model.x0, so);

  ChildProcess p({estimator_bin(), "--building", paper_building(), "--method", "mhe", "--max-duration-s", "0.3"},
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

}  // namespace
