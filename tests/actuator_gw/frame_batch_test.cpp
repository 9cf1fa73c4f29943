// FrameBatch (actuator_gw/frame_batch.hpp): per interface, in order, one send call per interface per flush.
#include "actuator_gw/frame_batch.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <utility>

namespace hil::can {
namespace {

CanFrame frame(uint32_t id) {
  CanFrame f;
  f.id = id;
  f.dlc = 1;
  f.data[0] = static_cast<uint8_t>(id);
  return f;
}

std::vector<uint32_t> ids(const std::vector<CanFrame>& frames) {
  std::vector<uint32_t> v;
  for (const auto& f : frames) v.push_back(f.id);
  return v;
}

TEST(FrameBatch, KeepsTheOrderPerInterfaceAndSendsOncePerInterface) {
  FrameBatch batch(3);
  batch.add(1, frame(0x201));
  batch.add(0, frame(0x181));
  batch.add(std::vector<OutgoingFrame>{{1, frame(0x202)}, {0, frame(0x182)}, {1, frame(0x080)}});
  batch.add(0, std::vector<CanFrame>{frame(0x701), frame(0x702)});
  EXPECT_EQ(batch.size(), 7u);
  EXPECT_TRUE(batch.frames(2).empty());

  std::vector<std::pair<std::size_t, std::vector<uint32_t>>> calls;
  const auto r = batch.flush([&](std::size_t i, const std::vector<CanFrame>& f) {
    calls.emplace_back(i, ids(f));
    return f.size();
  });
  ASSERT_EQ(calls.size(), 2u);  // interface 2 had nothing: no call
  EXPECT_EQ(calls[0].first, 0u);
  EXPECT_EQ(calls[0].second, (std::vector<uint32_t>{0x181, 0x182, 0x701, 0x702}));
  EXPECT_EQ(calls[1].first, 1u);
  EXPECT_EQ(calls[1].second, (std::vector<uint32_t>{0x201, 0x202, 0x080}));
  EXPECT_EQ(r.calls, 2u);
  EXPECT_EQ(r.sent, 7u);
  EXPECT_EQ(r.dropped, 0u);
  EXPECT_TRUE(batch.empty());
  EXPECT_EQ(batch.peak(0), 4u);
  EXPECT_EQ(batch.peak(1), 3u);
  EXPECT_EQ(batch.peak(2), 0u);
}

TEST(FrameBatch, UnsentFramesAreDroppedNotKeptForTheNextFlush) {
  FrameBatch batch(2);
  for (uint32_t id = 1; id <= 5; ++id) batch.add(0, frame(id));
  batch.add(1, frame(0x80));
  // Interface 0 takes 2 of 5 (tx queue full), interface 1 fails entirely.
  const auto r = batch.flush([](std::size_t i, const std::vector<CanFrame>&) { return i == 0 ? 2 : 0; });
  EXPECT_EQ(r.calls, 2u);
  EXPECT_EQ(r.sent, 2u);
  EXPECT_EQ(r.dropped, 4u);
  EXPECT_TRUE(batch.empty());

  batch.add(0, frame(9));
  std::vector<uint32_t> seen;
  batch.flush([&](std::size_t, const std::vector<CanFrame>& f) {
    seen = ids(f);
    return f.size();
  });
  EXPECT_EQ(seen, (std::vector<uint32_t>{9}));  // only the new frame: nothing stale carried over
  EXPECT_EQ(batch.peak(0), 5u);
}

TEST(FrameBatch, EmptyBatchMakesNoCallAndUnknownInterfaceThrows) {
  FrameBatch batch(1);
  int calls = 0;
  const auto r = batch.flush([&](std::size_t, const std::vector<CanFrame>&) {
    ++calls;
    return std::size_t{0};
  });
  EXPECT_EQ(calls, 0);
  EXPECT_EQ(r.calls, 0u);
  EXPECT_THROW(batch.add(1, frame(1)), std::out_of_range);
  EXPECT_TRUE(batch.empty());
  batch.add(0, frame(1));
  batch.clear();
  EXPECT_TRUE(batch.empty());
}

}  // namespace
}  // namespace hil::can
