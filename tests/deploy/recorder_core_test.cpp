// hil-recorder's logic without DDS (deploy/recorder/recorder_core.hpp): the bounded queue counts what it drops
// per topic and keeps the order; the reader thread's sync() and stop() leave every sample taken before them in
// the queue, and what is queued at stop reaches the record; the protocol's commands parse as before. No
// wall-clock bound anywhere: the threads are waited for by their own synchronisation, never by a timeout.
#include <gtest/gtest.h>

#include <sys/eventfd.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "deploy/recorder/recorder_core.hpp"

namespace {
using hil::record::Command;
using hil::record::SampleQueue;
using hil::record::TakeLoop;
using hil::record::Taken;

hil::msg::SensorFrame frame(uint64_t seq, std::size_t n_values = 8) {
  hil::msg::SensorFrame f;
  f.seq(seq);
  f.stamp_ns(seq * 1'000'000ull);
  f.values(std::vector<double>(n_values, static_cast<double>(seq)));
  f.valid(std::vector<bool>(n_values, true));
  return f;
}

hil::msg::PlantTruth truth(uint64_t seq) {
  hil::msg::PlantTruth t;
  t.seq(seq);
  t.stamp_ns(seq * 10'000'000ull);
  t.x(std::vector<double>(4, 1.0));
  t.hamiltonian_J(100.0 - static_cast<double>(seq));
  return t;
}

std::string temp_path(const char* tag) {
  return (std::filesystem::temp_directory_path() /
          ("hil_recorder_core_test_" + std::to_string(::getpid()) + tag)).string();
}

// A stand-in for the DDS readers: samples "delivered" by the test, taken by the loop's pass.
struct FakeReaders {
  std::mutex mutex;
  std::vector<hil::msg::SensorFrame> delivered;
  int fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  ~FakeReaders() { ::close(fd); }
  void deliver(uint64_t seq) {
    {
      std::lock_guard lock(mutex);
      delivered.push_back(frame(seq));
    }
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(fd, &one, sizeof one);
  }
  void take_into(SampleQueue& q) {
    std::vector<hil::msg::SensorFrame> now;
    {
      std::lock_guard lock(mutex);
      now.swap(delivered);
    }
    for (auto& f : now) q.push({std::move(f), 0.0});
  }
};

std::vector<uint64_t> seqs(const std::vector<Taken>& v) {
  std::vector<uint64_t> out;
  for (const Taken& t : v) out.push_back(std::get<hil::msg::SensorFrame>(t.message).seq());
  return out;
}

TEST(SampleQueue, KeepsTheOrderAcrossTopics) {
  SampleQueue q(1 << 20);
  for (uint64_t i = 0; i < 10; ++i) {
    ASSERT_TRUE(q.push({frame(i), 0.1 * static_cast<double>(i)}));
    if (i % 3 == 0) ASSERT_TRUE(q.push({truth(i), 0.0}));
  }
  std::vector<Taken> out;
  EXPECT_EQ(q.pop_all(out), 14u);
  EXPECT_EQ(q.bytes(), 0u);
  std::vector<std::string> order;
  for (const Taken& t : out) order.emplace_back(hil::record::topic_of(t.message));
  EXPECT_EQ(order.front(), "plant/sensors");
  EXPECT_EQ(order[1], "plant/truth");
  std::vector<uint64_t> sensor_seqs;
  for (const Taken& t : out)
    if (auto* f = std::get_if<hil::msg::SensorFrame>(&t.message)) sensor_seqs.push_back(f->seq());
  EXPECT_EQ(sensor_seqs, (std::vector<uint64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  EXPECT_DOUBLE_EQ(out[out.size() - 2].wall_s, 0.9);  // the last frame (a truth sample after it)
}

TEST(SampleQueue, CountsWhatItDropsPerTopicAndKeepsWhatItTook) {
  const std::size_t one = hil::record::approx_bytes(frame(0));
  SampleQueue q(10 * one);
  int refused = 0;
  for (uint64_t i = 0; i < 25; ++i) refused += q.push({frame(i), 0.0}) ? 0 : 1;
  EXPECT_EQ(refused, 15);
  EXPECT_EQ(q.dropped("plant/sensors"), 15);
  EXPECT_EQ(q.dropped("plant/truth"), 0);
  EXPECT_EQ(q.high_water_bytes(), 10 * one);
  std::vector<Taken> out;
  q.pop_all(out);
  EXPECT_EQ(seqs(out), (std::vector<uint64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));  // the oldest are kept, in order
  // Room again: the queue takes the next ones, and the count of drops stays.
  EXPECT_TRUE(q.push({frame(25), 0.0}));
  EXPECT_EQ(q.dropped("plant/sensors"), 15);
  EXPECT_EQ(q.dropped_all().size(), 1u);
}

TEST(TakeLoop, SyncLeavesEverySampleDeliveredBeforeItInTheQueue) {
  FakeReaders readers;
  SampleQueue q(64 << 20);
  TakeLoop loop([&] { readers.take_into(q); }, {readers.fd}, 1000);  // wakes on the fd, not the period
  loop.start();
  std::vector<Taken> got;
  uint64_t next = 0;
  for (int round = 0; round < 50; ++round) {
    for (int i = 0; i < 37; ++i) readers.deliver(next++);
    loop.sync();
    q.pop_all(got);
    ASSERT_EQ(got.size(), next) << "round " << round;
  }
  loop.stop();
  std::vector<uint64_t> want(next);
  for (uint64_t i = 0; i < next; ++i) want[i] = i;
  EXPECT_EQ(seqs(got), want);
  EXPECT_GE(loop.passes(), 51u);
}

TEST(TakeLoop, WhatIsDeliveredAndQueuedAtStopReachesTheRecord) {
  const std::string path = temp_path("_stop.h5");
  FakeReaders readers;
  SampleQueue q(64 << 20);
  {
    hil::record::RecordFile file(path, hil::record::record_topics(), {{"format", "test"}});
    hil::record::RowWriter rows(file, {}, "");
    TakeLoop loop([&] { readers.take_into(q); }, {readers.fd}, 5);
    loop.start();
    // A producer delivers while the writer writes some of it; stop comes while samples are delivered but not
    // yet taken, and taken but not yet written.
    std::thread producer([&] {
      for (uint64_t i = 0; i < 3000; ++i) readers.deliver(i);
    });
    for (int i = 0; i < 20; ++i) rows.write_all(q);
    producer.join();
    loop.stop();            // the last pass takes what is still delivered
    rows.write_all(q);      // and the writer writes what is queued
    file.close();
  }
  std::size_t n = 0, cols = 0;
  const std::vector<double> seq = hil::record::read_column(path, "plant_sensors", "seq", &n, &cols);
  ASSERT_EQ(n, 3000u);
  for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(seq[i], static_cast<double>(i)) << "row " << i;
  std::filesystem::remove(path);
}

TEST(TakeLoop, NeverStartedStopStillTakesOnce) {
  FakeReaders readers;
  SampleQueue q(1 << 20);
  TakeLoop loop([&] { readers.take_into(q); }, {});
  readers.deliver(7);
  loop.sync();  // no thread: the pass runs here
  readers.deliver(8);
  loop.stop();
  std::vector<Taken> got;
  q.pop_all(got);
  EXPECT_EQ(seqs(got), (std::vector<uint64_t>{7, 8}));
}

TEST(RowWriter, WritesRowsAndKeepsTheNewestTruth) {
  const std::string path = temp_path("_rows.h5");
  {
    hil::record::RecordFile file(path, hil::record::record_topics(), {});
    hil::record::RowWriter rows(file, {}, "");
    rows.write({truth(1), 0.5});
    rows.write({truth(2), 0.6});
    rows.write({frame(3), 0.7});
    EXPECT_DOUBLE_EQ(rows.sim_time_s(), 0.02);
    EXPECT_DOUBLE_EQ(rows.energy_J(), 98.0);
    EXPECT_DOUBLE_EQ(rows.initial_energy_J(), 99.0);
    EXPECT_EQ(rows.last_stamp_ns(), 20'000'000ull);
    file.close();
  }
  std::size_t n = 0, cols = 0;
  const auto wall = hil::record::read_column(path, "plant_truth", "wall_s", &n, &cols);
  ASSERT_EQ(n, 2u);
  EXPECT_DOUBLE_EQ(wall[1], 0.6);
  hil::record::read_column(path, "plant_sensors", "values", &n, &cols);
  EXPECT_EQ(n, 1u);
  EXPECT_EQ(cols, 8u);
  std::filesystem::remove(path);
}

TEST(Command, ParsesTheProtocolAsBefore) {
  EXPECT_EQ(hil::record::parse_command("status", 0).kind, Command::Kind::kStatus);
  EXPECT_EQ(hil::record::parse_command("stop", 0).kind, Command::Kind::kStop);
  EXPECT_EQ(hil::record::parse_command("", 0).kind, Command::Kind::kNone);
  const Command f = hil::record::parse_command("fault plant_sim sensor_stuck 0.5 3 1.5", 42);
  ASSERT_EQ(f.kind, Command::Kind::kFault);
  EXPECT_EQ(f.fault.stamp_ns(), 42u);
  EXPECT_EQ(f.fault.target(), "plant_sim");
  EXPECT_EQ(f.fault.kind(), "sensor_stuck");
  EXPECT_EQ(f.fault.parameters(), (std::vector<double>{3, 1.5}));
  const Command fa = hil::record::parse_command("fault_at 0.25 mpc crash 0", 42);
  ASSERT_EQ(fa.kind, Command::Kind::kFault);
  EXPECT_EQ(fa.fault.stamp_ns(), 250'000'000u);
  EXPECT_EQ(hil::record::parse_command("fault_at -1 mpc crash 0", 0).error,
            "fault_at: expected T_S (>= 0) TARGET KIND DURATION_S [P...]");
  EXPECT_EQ(hil::record::parse_command("fault mpc", 0).error, "fault: expected TARGET KIND DURATION_S [P...]");
  const Command h = hil::record::parse_command("health launcher 1 77 text with spaces", 9);
  ASSERT_EQ(h.kind, Command::Kind::kHealth);
  EXPECT_EQ(h.health.text(), "text with spaces");
  EXPECT_EQ(h.health.code(), 77u);
  EXPECT_EQ(h.health.stamp_ns(), 9u);
  EXPECT_EQ(hil::record::parse_command("frobnicate", 0).error, "unknown command 'frobnicate'");
  EXPECT_TRUE(hil::record::needs_sync("status"));
  EXPECT_TRUE(hil::record::needs_sync("fault_at 1 a b 0"));
  EXPECT_FALSE(hil::record::needs_sync("stop"));
}

TEST(LineBuffer, SplitsLinesAcrossReads) {
  hil::record::LineBuffer b;
  b.append("sta", 3);
  EXPECT_FALSE(b.next());
  b.append("tus\nstop\npart", 13);
  EXPECT_EQ(*b.next(), "status");
  EXPECT_EQ(*b.next(), "stop");
  EXPECT_FALSE(b.next());
}
}  // namespace
