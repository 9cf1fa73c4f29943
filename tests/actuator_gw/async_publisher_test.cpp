// AsyncPublisher (actuator_gw/async_publisher.hpp): events reach the sink in order from another thread,
// post() never waits for a blocked sink (it drops and counts beyond capacity), flush() and the destructor
// hand over what is queued. Runs under ASan (label unit) and ThreadSanitizer (label tsan).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "actuator_gw/async_publisher.hpp"

namespace {

using namespace std::chrono_literals;
using hil::can::AsyncPublisher;

// A sink that records what it got, and can be held closed (a DDS writer blocked in write()).
struct Sink {
  std::mutex mutex;
  std::condition_variable cv;
  bool open = true;
  std::vector<int> got;
  std::thread::id thread;
  void operator()(const int& e) {
    std::unique_lock<std::mutex> lock(mutex);
    cv.wait(lock, [this] { return open; });
    got.push_back(e);
    thread = std::this_thread::get_id();
  }
  void set_open(bool o) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      open = o;
    }
    cv.notify_all();
  }
  std::vector<int> events() {
    std::lock_guard<std::mutex> lock(mutex);
    return got;
  }
};

TEST(AsyncPublisher, DeliversInOrderOnItsOwnThread) {
  Sink sink;
  AsyncPublisher<int> pub([&](const int& e) { sink(e); });
  for (int i = 0; i < 500; ++i) ASSERT_TRUE(pub.post(i));
  ASSERT_TRUE(pub.flush(5s));
  const auto got = sink.events();
  ASSERT_EQ(got.size(), 500u);
  for (int i = 0; i < 500; ++i) EXPECT_EQ(got[i], i);
  std::lock_guard<std::mutex> lock(sink.mutex);
  EXPECT_NE(sink.thread, std::this_thread::get_id());
  EXPECT_EQ(pub.dropped(), 0u);
}

TEST(AsyncPublisher, ABlockedSinkNeverBlocksPostBeyondCapacityItDropsAndCounts) {
  Sink sink;
  sink.set_open(false);
  AsyncPublisher<int> pub([&](const int& e) { sink(e); }, 10);
  // One event may already be in the sink (taken from the queue), so 11 fit; the rest are dropped.
  int accepted = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 100; ++i) accepted += pub.post(i) ? 1 : 0;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);  // a generous bound: post() must not wait for the sink
  EXPECT_GE(accepted, 10);
  EXPECT_LE(accepted, 11);
  EXPECT_EQ(pub.dropped(), static_cast<uint64_t>(100 - accepted));
  EXPECT_FALSE(pub.flush(50ms));  // still blocked
  sink.set_open(true);
  EXPECT_TRUE(pub.flush(5s));
  EXPECT_EQ(sink.events().size(), static_cast<std::size_t>(accepted));
}

TEST(AsyncPublisher, ManyPostersAndTheDestructorHandOverEverything) {
  Sink sink;
  {
    AsyncPublisher<int> pub([&](const int& e) { sink(e); }, 100000);
    std::vector<std::thread> posters;
    for (int t = 0; t < 4; ++t)
      posters.emplace_back([&pub, t] {
        for (int i = 0; i < 1000; ++i) pub.post(t * 1000 + i);
      });
    for (auto& p : posters) p.join();
  }  // the destructor delivers what is still queued
  auto got = sink.events();
  ASSERT_EQ(got.size(), 4000u);
  // Each poster's events keep their order.
  std::vector<int> last(4, -1);
  for (int e : got) {
    EXPECT_GT(e % 1000, last[e / 1000]) << e;
    last[e / 1000] = e % 1000;
  }
}

}  // namespace
