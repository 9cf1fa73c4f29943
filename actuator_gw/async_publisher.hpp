#pragma once
// AsyncPublisher: hands events to a sink on a thread of its own, so the caller never waits for it.
//
// actuator_gw publishes its health events through one: a reliable KEEP_ALL DDS writer may block in write(),
// and the CAN loop must never wait for DDS. Its sink (actuator_gw/gateway_dds_io.hpp) is
// hil::dds::Process::publish_health (idl/process_startup.hpp: written to system/health and logged, on the
// publisher's thread) plus actuators/health for the events that name cylinders. At most `capacity` events wait; beyond that they are
// counted (dropped()) and dropped, never blocking post().
//
// Ports: post() (any thread), the sink (called on the publisher's thread, one event at a time, in order).
// Lifecycle: the thread starts in the constructor; flush() waits (bounded) until every posted event went to
// the sink; the destructor hands the remaining queue to the sink, then joins. Tested in
// tests/actuator_gw/async_publisher_test.cpp, also under ThreadSanitizer (`deploy/hil tsan`).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace hil::can {

template <class Event>
class AsyncPublisher final {
 public:
  using Sink = std::function<void(const Event&)>;

  explicit AsyncPublisher(Sink sink, std::size_t capacity = 1000)
      : sink_(std::move(sink)), capacity_(capacity), thread_([this] { run(); }) {}
  ~AsyncPublisher() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_one();
    thread_.join();
  }
  AsyncPublisher(const AsyncPublisher&) = delete;
  AsyncPublisher& operator=(const AsyncPublisher&) = delete;

  // Queues the event; returns false (and counts it) when `capacity` events already wait.
  bool post(Event e) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (queue_.size() >= capacity_) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
      queue_.push_back(std::move(e));
    }
    cv_.notify_one();
    return true;
  }
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

  // Waits at most `timeout` until every posted event has been handed to the sink; true if it was.
  bool flush(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return idle_.wait_for(lock, timeout, [this] { return queue_.empty() && !writing_; });
  }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      while (!queue_.empty()) {
        Event e = std::move(queue_.front());
        queue_.pop_front();
        writing_ = true;
        lock.unlock();
        sink_(e);
        lock.lock();
        writing_ = false;
      }
      idle_.notify_all();
      if (stop_) return;
    }
  }

  Sink sink_;
  const std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable cv_;    // post/stop -> the thread
  std::condition_variable idle_;  // the thread -> flush
  std::deque<Event> queue_;
  bool stop_ = false;
  bool writing_ = false;
  std::atomic<uint64_t> dropped_{0};
  std::thread thread_;  // last: starts after every member above is constructed
};

}  // namespace hil::can
