// ActuatorStateMerger (idl/actuator_state_merge.hpp) and the partial actuators/state of a gateway of one
// interface group (idl/actuator_status.hpp, kStatusNotCarried): docs/actuator_gw.md, "Several gateways".
#include <gtest/gtest.h>

#include <vector>

#include "idl/actuator_state_merge.hpp"
#include "idl/actuator_status.hpp"
#include "idl/sample_checks.hpp"

namespace {

using hil::dds::ActuatorStateMerger;
using hil::dds::check_actuator_state;
using hil::dds::kStatusNotCarried;
using Kind = ActuatorStateMerger::Event::Kind;

constexpr int64_t kTimeout = 1'000'000'000;  // 1 s

// A gateway's sample at stamp: the cylinders in `own` carry force base + i, the others are not carried.
hil::msg::ActuatorState partial(uint64_t stamp, uint64_t seq, const std::vector<std::size_t>& own, std::size_t n,
                                double base = 100.0) {
  hil::msg::ActuatorState s;
  s.stamp_ns(stamp);
  s.seq(seq);
  s.force_N(std::vector<double>(n, 0.0));
  s.stroke_m(std::vector<double>(n, 0.0));
  s.status(std::vector<uint8_t>(n, kStatusNotCarried));
  for (std::size_t i : own) {
    s.force_N()[i] = base + static_cast<double>(i);
    s.stroke_m()[i] = 0.01;
    s.status()[i] = 1;  // ACTIVE
  }
  return s;
}

TEST(PartialActuatorState, NotCarriedEntriesAreExactlyZeroAndAtLeastOneIsCarried) {
  auto s = partial(10, 1, {0, 2}, 4);
  EXPECT_FALSE(check_actuator_state(s, 4));
  s.force_N()[1] = 5.0;  // a force on a cylinder the sample does not carry
  ASSERT_TRUE(check_actuator_state(s, 4));
  EXPECT_NE(check_actuator_state(s, 4)->find("status[1]"), std::string::npos);
  s = partial(10, 1, {0, 2}, 4);
  s.status()[1] = kStatusNotCarried | 0x40;  // not carried and node lost: not a valid byte
  EXPECT_TRUE(check_actuator_state(s, 4));
  s = partial(10, 1, {}, 4);  // carries nothing
  ASSERT_TRUE(check_actuator_state(s, 4));
  EXPECT_NE(check_actuator_state(s, 4)->find("no cylinder carried"), std::string::npos);
  s = partial(10, 1, {0, 2}, 4);
  s.status()[3] = 0x10;  // bits 4..5 stay reserved
  EXPECT_TRUE(check_actuator_state(s, 4));
  EXPECT_TRUE(check_actuator_state(partial(10, 1, {0, 2}, 3), 4));  // wrong width
}

TEST(ActuatorStateMerger, AFullSampleIsReadyAtOnce) {
  ActuatorStateMerger m(3, kTimeout);
  m.add(partial(10, 7, {0, 1, 2}, 3), 0);
  const auto out = m.ready(0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].stamp_ns(), 10u);
  EXPECT_EQ(out[0].seq(), 7u);
  EXPECT_EQ(out[0].force_N(), (std::vector<double>{100, 101, 102}));
  EXPECT_TRUE(m.take_events().empty());
}

TEST(ActuatorStateMerger, WaitsForEveryGatewayOfTheStampThenMergesThem) {
  ActuatorStateMerger m(4, kTimeout);
  m.add(partial(10, 3, {0, 1}, 4), 0);
  EXPECT_TRUE(m.ready(5).empty());
  ASSERT_TRUE(m.next_deadline_ns());
  EXPECT_EQ(*m.next_deadline_ns(), kTimeout);
  m.add(partial(20, 4, {0, 1}, 4), 6);  // the next stamp of the first gateway does not complete the first
  EXPECT_TRUE(m.ready(7).empty());
  m.add(partial(10, 3, {2, 3}, 4, 200.0), 8);
  const auto out = m.ready(9);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].stamp_ns(), 10u);
  EXPECT_EQ(out[0].force_N(), (std::vector<double>{100, 101, 202, 203}));
  EXPECT_EQ(out[0].status(), (std::vector<uint8_t>{1, 1, 1, 1}));
  EXPECT_FALSE(check_actuator_state(out[0], 4));
  EXPECT_TRUE(m.take_events().empty());
  EXPECT_EQ(m.n_lost(), 0u);
}

TEST(ActuatorStateMerger, AStoppedGatewayCostsOneTimeoutThenItsCylindersAreLostAndNotWaitedFor) {
  ActuatorStateMerger m(4, kTimeout);
  m.add(partial(10, 1, {0, 1}, 4), 0);
  EXPECT_TRUE(m.ready(kTimeout - 1).empty());
  auto out = m.ready(kTimeout);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].force_N(), (std::vector<double>{100, 101, 0, 0}));
  EXPECT_EQ(out[0].status()[2], kStatusNotCarried);
  auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, Kind::kLost);
  EXPECT_EQ(ev[0].actuators, (std::vector<std::size_t>{2, 3}));
  EXPECT_TRUE(m.lost(2) && m.lost(3) && !m.lost(0));
  // The next tick: the living gateway alone completes it.
  m.add(partial(20, 2, {0, 1}, 4), kTimeout + 1);
  out = m.ready(kTimeout + 1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].stamp_ns(), 20u);
  // The stopped gateway is back: its cylinders are expected again.
  m.add(partial(30, 3, {2, 3}, 4), kTimeout + 2);
  ev = m.take_events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, Kind::kBack);
  EXPECT_EQ(m.n_lost(), 0u);
  EXPECT_TRUE(m.ready(kTimeout + 3).empty());  // 30 waits for the first gateway again
  m.add(partial(30, 3, {0, 1}, 4), kTimeout + 4);
  EXPECT_EQ(m.ready(kTimeout + 4).size(), 1u);
}

TEST(ActuatorStateMerger, ACylinderClaimedByTwoGatewaysIsAConflictAndTheFirstValueStays) {
  ActuatorStateMerger m(3, kTimeout);
  m.add(partial(10, 1, {0, 1}, 3), 0);
  m.add(partial(10, 1, {0, 1}, 3), 1);  // the same sample again: a duplicate, no conflict
  EXPECT_TRUE(m.take_events().empty());
  m.add(partial(10, 1, {1, 2}, 3, 500.0), 2);  // claims cylinder 1 with another force
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, Kind::kConflict);
  EXPECT_EQ(ev[0].actuators, (std::vector<std::size_t>{1}));
  EXPECT_EQ(m.conflicts(), 1u);
  const auto out = m.ready(3);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].force_N(), (std::vector<double>{100, 101, 502}));
}

TEST(ActuatorStateMerger, LateSamplesAreDroppedAndTheOutputsStampsOnlyIncrease) {
  ActuatorStateMerger m(2, kTimeout);
  m.add(partial(10, 1, {0}, 2), 0);
  m.add(partial(20, 2, {0}, 2), 1);
  m.add(partial(20, 2, {1}, 2), 2);  // 20 complete: 10 goes out first, as partial, cylinder 1 lost
  auto out = m.ready(3);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].stamp_ns(), 10u);
  EXPECT_EQ(out[1].stamp_ns(), 20u);
  EXPECT_EQ(out[1].force_N(), (std::vector<double>{100, 101}));
  m.add(partial(10, 1, {1}, 2), 4);  // late: dropped, but its cylinder is back
  EXPECT_EQ(m.late_samples(), 1u);
  EXPECT_TRUE(m.ready(5).empty());
  EXPECT_FALSE(m.lost(1));
}

TEST(ActuatorStateMerger, KeepsAtMostMaxPendingStamps) {
  ActuatorStateMerger m(2, kTimeout);
  for (uint64_t k = 1; k <= ActuatorStateMerger::kMaxPending + 5; ++k) m.add(partial(k, k, {0}, 2), 0);
  // The oldest went out as partial when the 65th arrived, which lost cylinder 1: every stamp is complete now.
  EXPECT_TRUE(m.lost(1));
  const auto out = m.ready(1);
  ASSERT_EQ(out.size(), ActuatorStateMerger::kMaxPending + 5);
  for (std::size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].stamp_ns(), k + 1);
}

}  // namespace

// --- real time: the newest entry per cylinder (NewestActuatorState) -------------------------------------------

namespace {
using hil::dds::NewestActuatorState;

TEST(NewestActuatorState, TwoGatewaysOfOtherStampsMakeOneStateAtOnce) {
  NewestActuatorState m(4, kTimeout);
  EXPECT_FALSE(m.take(0));  // nothing yet
  m.add(partial(10'003'000, 1, {0, 1}, 4, 100.0), 0);  // gateway 0's SYNC 3 ms after the tick
  auto s = m.take(1);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N(), (std::vector<double>{100.0, 101.0, 0.0, 0.0}));
  EXPECT_EQ(s->status()[2], kStatusNotCarried);  // no sample of gateway 1 yet: not carried, not lost
  EXPECT_FALSE(m.lost(2));
  EXPECT_FALSE(m.take(2));  // handed out once per change
  m.add(partial(10'007'500, 7, {2, 3}, 4, 200.0), 3);  // gateway 1's, another stamp
  s = m.take(4);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N(), (std::vector<double>{100.0, 101.0, 202.0, 203.0}));
  EXPECT_EQ(s->stamp_ns(), 10'007'500u);  // the newest sample's stamp and seq
  EXPECT_EQ(s->seq(), 7u);
  // The next period of gateway 0 replaces its cylinders only.
  m.add(partial(20'003'000, 2, {0, 1}, 4, 110.0), 5);
  s = m.take(6);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N(), (std::vector<double>{110.0, 111.0, 202.0, 203.0}));
  EXPECT_TRUE(m.take_events().empty());
}

TEST(NewestActuatorState, AStoppedGatewaysCylindersAreLostAfterTheTimeoutAndBackWithItsNextSample) {
  NewestActuatorState m(4, kTimeout);
  m.add(partial(10, 1, {0, 1}, 4), 0);
  m.add(partial(12, 1, {2, 3}, 4), 0);
  ASSERT_TRUE(m.take(0));
  EXPECT_EQ(m.next_deadline_ns(), kTimeout);
  m.add(partial(20, 2, {0, 1}, 4), kTimeout / 2);  // gateway 1 stopped
  ASSERT_TRUE(m.take(kTimeout / 2));
  EXPECT_TRUE(m.take_events().empty());
  auto s = m.take(kTimeout);  // gateway 1's last sample is a timeout old: its cylinders lost, without a sample
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N(), (std::vector<double>{100.0, 101.0, 0.0, 0.0}));
  EXPECT_EQ(s->status()[3], kStatusNotCarried);
  EXPECT_TRUE(m.lost(2) && m.lost(3) && !m.lost(0));
  auto e = m.take_events();
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].kind, Kind::kLost);
  EXPECT_EQ(e[0].actuators, (std::vector<std::size_t>{2, 3}));
  EXPECT_EQ(m.next_deadline_ns(), kTimeout / 2 + kTimeout);  // gateway 0's cylinders only
  m.add(partial(30, 3, {2, 3}, 4, 300.0), kTimeout + 1);
  s = m.take(kTimeout + 1);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N()[2], 302.0);
  e = m.take_events();
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].kind, Kind::kBack);
  EXPECT_FALSE(m.lost(2));
}

TEST(NewestActuatorState, AnOlderEntryOfACylinderIsLateAndIgnored) {
  NewestActuatorState m(2, kTimeout);
  m.add(partial(20, 2, {0}, 2, 100.0), 0);
  m.add(partial(10, 1, {0, 1}, 2, 500.0), 1);  // older for cylinder 0, the first for cylinder 1
  auto s = m.take(2);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_N(), (std::vector<double>{100.0, 501.0}));
  EXPECT_EQ(s->stamp_ns(), 20u);  // never goes back
  EXPECT_EQ(m.late_entries(), 1u);
}

}  // namespace

// The consumers' one interface (PartialStateMerge): by stamp waits for the stamp's other part, by cylinder does not.
namespace {
TEST(PartialStateMerge, ByStampWaitsForTheStampByCylinderHandsOutEachChange) {
  using By = hil::dds::PartialStateMerge::By;
  hil::dds::PartialStateMerge stamp(2, kTimeout, By::kStamp), cylinder(2, kTimeout, By::kCylinder);
  for (auto* m : {&stamp, &cylinder}) m->add(partial(10, 1, {0}, 2), 0);
  EXPECT_TRUE(stamp.ready(1).empty());
  ASSERT_EQ(cylinder.ready(1).size(), 1u);
  EXPECT_TRUE(cylinder.ready(2).empty());  // nothing new
  for (auto* m : {&stamp, &cylinder}) m->add(partial(12, 1, {1}, 2), 3);  // the other gateway, another stamp
  EXPECT_TRUE(stamp.ready(4).empty()) << "stamp 10 still lacks cylinder 1, stamp 12 cylinder 0";
  const auto c = cylinder.ready(4);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].force_N(), (std::vector<double>{100.0, 101.0}));
  EXPECT_EQ(stamp.next_deadline_ns(), kTimeout);
  EXPECT_EQ(cylinder.next_deadline_ns(), kTimeout);
  EXPECT_TRUE(stamp.take_events().empty());
  EXPECT_TRUE(cylinder.take_events().empty());
}
}  // namespace
