// estimator/force_history.hpp: the estimator's known input over a sensor interval, with plant_sim's expiry
// rule for mpc/command (an expired command is zero forces until a fresh one; hil::dds::command_expired).
#include <gtest/gtest.h>

#include "estimator/force_history.hpp"

namespace {
using hil::estimator::ForceHistory;
constexpr uint64_t kP = 10'000'000;  // 100 Hz control period
constexpr uint64_t kF = 1'000'000;   // 1 kHz sensor period

TEST(ForceHistory, LatestSampleStampedBeforeTheFrameAndZeroBeforeAny) {
  ForceHistory h;
  EXPECT_TRUE(h.input_before(5 * kF, 0, 2).isZero());
  h.add(0, {1.0, 2.0});
  h.add(kP, {3.0, 4.0});
  EXPECT_EQ(h.latest_stamp_ns(), kP);
  EXPECT_EQ(h.input_before(kP, 0, 2), Eigen::Vector2d(1.0, 2.0));           // strictly before the frame
  EXPECT_EQ(h.input_before(kP + kF, kP, 2), Eigen::Vector2d(3.0, 4.0));
  EXPECT_EQ(h.input_before(100 * kP, 99 * kP, 2), Eigen::Vector2d(3.0, 4.0));  // no valid_until: never expires
}

TEST(ForceHistory, AnExpiredCommandIsZeroAsInThePlantAndAFreshOneAppliesAgain) {
  ForceHistory h;
  h.add(4 * kP, {5.0, -5.0}, 6 * kP);  // the mpc's command of tick 4, valid for two periods
  // Ticks 5 and 6 still apply it (valid_until = t_6 is inclusive); from tick 7 on it has expired.
  EXPECT_EQ(h.input_before(5 * kP + kF, 5 * kP, 2), Eigen::Vector2d(5.0, -5.0));
  EXPECT_EQ(h.input_before(6 * kP + kF, 6 * kP, 2), Eigen::Vector2d(5.0, -5.0));
  EXPECT_TRUE(h.input_before(7 * kP + kF, 7 * kP, 2).isZero());
  EXPECT_TRUE(h.input_before(9 * kP + kF, 9 * kP, 2).isZero());
  h.add(10 * kP, {7.0, 8.0}, 12 * kP);
  EXPECT_EQ(h.input_before(10 * kP + kF, 10 * kP, 2), Eigen::Vector2d(7.0, 8.0));
  // An older expired sample does not stand in for the newest one.
  EXPECT_TRUE(h.input_before(13 * kP + kF, 13 * kP, 2).isZero());
}

TEST(ForceHistory, KeepsOnlyTheNewestSamples) {
  ForceHistory h;
  for (uint64_t k = 0; k < ForceHistory::kCapacity + 10; ++k) h.add(k * kP, {static_cast<double>(k)});
  // The oldest are gone: before the oldest kept one there is no sample, so the input is zero.
  EXPECT_TRUE(h.input_before(5 * kP, 4 * kP, 1).isZero());
  EXPECT_EQ(h.input_before(20 * kP + kF, 20 * kP, 1)(0), 20.0);
}

TEST(CommandExpired, InclusiveValidUntilAndZeroMeansNone) {
  EXPECT_FALSE(hil::dds::command_expired(0, 1'000'000'000));
  EXPECT_FALSE(hil::dds::command_expired(20, 20));
  EXPECT_TRUE(hil::dds::command_expired(20, 21));
}
}  // namespace
