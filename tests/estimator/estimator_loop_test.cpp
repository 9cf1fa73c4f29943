// EstimatorLoop (estimator/estimator_loop.hpp) alone: its rules for the force inputs (draining, source, expiry,
// the lockstep wait), joining a running loop, lost frames, invalid readings, restarts, outliers, rejected samples
// and the model check, through a scripted EstimatorIo whose wall clock is simulated (a wait that finds nothing
// advances it by its timeout), and a recording StateEstimator. No DDS, no processes: fast, and run under the
// sanitizers (label unit).
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "estimator/estimator_loop.hpp"
#include "idl/actuator_status.hpp"

namespace {
using namespace std::chrono_literals;
using hil::estimator::EstimatorIo;
using hil::estimator::EstimatorLoop;
using hil::estimator::EstimatorLoopConfig;
using hil::estimator::EstimatorSummary;
using hil::estimator::InputTiming;
using hil::estimator::InputSource;
using Clock = std::chrono::steady_clock;

constexpr int kSensors = 3;
constexpr int kInputs = 2;
constexpr uint64_t kFrameNs = 1'000'000;     // 1 kHz sensor frames
constexpr uint64_t kTickNs = 10'000'000;     // 100 Hz control ticks: 10 frames per estimate

// Records every frame it is given; estimate() returns x_full = (frames so far, 0) and `outliers_per_estimate`.
class RecordingEstimator final : public hil::estimator::StateEstimator {
 public:
  RecordingEstimator() {
    model_.Ad = Eigen::MatrixXd::Identity(2, 2);
    model_.Bd = Eigen::MatrixXd::Zero(2, kInputs);
    model_.C = Eigen::MatrixXd::Zero(kSensors, 2);
  }
  void reset(const Eigen::VectorXd&) override { frames.clear(); }
  void add_frame(const hil::estimator::Frame& f) override { frames.push_back(f); }
  hil::estimator::Estimate estimate() override {
    hil::estimator::Estimate e;
    e.x_full = Eigen::Vector2d(static_cast<double>(frames.size()), 0.0);
    e.std_dev = Eigen::Vector2d(0.5, 0.5);
    e.residual = 1.0;
    e.solve_us = 12.4;
    e.outliers = outliers_per_estimate;
    e.worst_outlier_sensor = outliers_per_estimate > 0 ? 1 : -1;
    e.worst_outlier_sigma = 30.0;
    ++estimates;
    return e;
  }
  std::string method() const override { return "fake"; }
  const hil::estimator::EstimationModel& model() const override { return model_; }

  std::vector<hil::estimator::Frame> frames;
  int outliers_per_estimate = 0;
  int estimates = 0;

 private:
  hil::estimator::EstimationModel model_;
};

hil::msg::SensorFrame frame(uint64_t seq, double value = 1.0) {
  hil::msg::SensorFrame f;
  f.seq(seq);
  f.stamp_ns(seq * kFrameNs);
  f.values(std::vector<double>(kSensors, value));
  return f;
}
hil::msg::ActuatorCommand command(uint64_t stamp_ns, double force, uint64_t valid_until_ns = 0) {
  hil::msg::ActuatorCommand c;
  c.stamp_ns(stamp_ns);
  c.seq(stamp_ns / kTickNs);
  c.force_N(std::vector<double>(kInputs, force));
  c.valid_until_ns(valid_until_ns ? valid_until_ns : stamp_ns + 2 * kTickNs);
  return c;
}
hil::msg::ActuatorState actuator_state(uint64_t stamp_ns, double force) {
  hil::msg::ActuatorState s;
  s.stamp_ns(stamp_ns);
  s.seq(stamp_ns / kTickNs);
  s.force_N(std::vector<double>(kInputs, force));
  s.stroke_m(std::vector<double>(kInputs, 0.0));
  s.status(std::vector<uint8_t>(kInputs, 0));
  return s;
}

// One gateway's part (actuator_gw --interface): cylinder i at `force`, the others not carried.
hil::msg::ActuatorState part(uint64_t stamp_ns, std::size_t i, double force) {
  auto s = actuator_state(stamp_ns, 0.0);
  s.status(std::vector<uint8_t>(kInputs, hil::dds::kStatusNotCarried));
  s.status()[i] = 1;
  s.force_N()[i] = force;
  return s;
}

// Samples become available at their arrival time on the simulated wall clock (0 = at once). A wait finds the
// first sample that arrives within it (the clock jumps to its arrival) or lets the whole timeout pass.
// The stop is requested when the loop asks for a frame and no scripted frame is left.
class ScriptedIo final : public EstimatorIo {
 public:
  void add_frame(hil::msg::SensorFrame f, Clock::duration at = {}) { frames_.push_back({Clock::time_point(at), std::move(f)}); }
  void add_command(hil::msg::ActuatorCommand c, Clock::duration at = {}) {
    commands_.push_back({Clock::time_point(at), std::move(c)});
  }
  void add_state(hil::msg::ActuatorState s, Clock::duration at = {}) { states_.push_back({Clock::time_point(at), std::move(s)}); }
  void add_frames(uint64_t first, uint64_t last, Clock::duration at = {}) {
    for (uint64_t s = first; s <= last; ++s) add_frame(frame(s), at);
  }

  bool next_sensor_frame(hil::msg::SensorFrame& f, std::chrono::nanoseconds timeout) override {
    stop_ = stop_ || frames_.empty();
    return next(frames_, f, timeout);
  }
  bool next_actuator_state(hil::msg::ActuatorState& s, std::chrono::nanoseconds timeout) override {
    return next(states_, s, timeout);
  }
  bool next_command(hil::msg::ActuatorCommand& c, std::chrono::nanoseconds timeout) override {
    return next(commands_, c, timeout);
  }
  std::optional<std::string> model_mismatch() override {
    if (mismatch_after_polls >= 0 && polls_++ == mismatch_after_polls) return std::string("model/info: matrix hash differs");
    return std::nullopt;
  }
  void publish_estimate(const hil::msg::StateEstimate& e) override {
    estimates.push_back(e);
    published_at.push_back(now_);
  }
  void publish_health(const hil::msg::HealthEvent& e) override { events.push_back(e); }
  Clock::time_point now() override { return now_; }
  bool stop_requested() override { return stop_; }

  std::vector<hil::msg::HealthEvent> events_with(uint32_t code) const {
    std::vector<hil::msg::HealthEvent> out;
    for (const auto& e : events)
      if (e.code() == code) out.push_back(e);
    return out;
  }
  size_t frames_left() const { return frames_.size(); }

  std::vector<hil::msg::StateEstimate> estimates;
  std::vector<Clock::time_point> published_at;
  std::vector<hil::msg::HealthEvent> events;
  int mismatch_after_polls = -1;  // >= 0: model_mismatch() reports one at this poll (0: the first)

 private:
  template <class T>
  using Queue = std::deque<std::pair<Clock::time_point, T>>;
  template <class T>
  bool next(Queue<T>& q, T& out, std::chrono::nanoseconds timeout) {
    if (!q.empty() && q.front().first <= now_ + timeout) {
      now_ = std::max(now_, q.front().first);
      out = std::move(q.front().second);
      q.pop_front();
      return true;
    }
    now_ += timeout;
    return false;
  }
  Queue<hil::msg::SensorFrame> frames_;
  Queue<hil::msg::ActuatorCommand> commands_;
  Queue<hil::msg::ActuatorState> states_;
  Clock::time_point now_{};
  bool stop_ = false;
  int polls_ = 0;
};

EstimatorLoopConfig config(InputSource source = InputSource::kCommand, double input_wait_ms = 0.0) {
  EstimatorLoopConfig c;
  c.method = "mhe";
  c.control_rate_hz = 100.0;
  c.sensor_rate_hz = 1000.0;
  c.input_wait_ms = input_wait_ms;
  c.input_source = source;
  c.sensor_names = {"s0", "s1", "s2"};
  c.force_max_N = {100.0, 100.0};
  return c;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// ---- estimates -------------------------------------------------------------------------------------------

TEST(EstimatorLoop, PublishesOneEstimatePerControlTickWithTheTickAsSeqAndStopsAtTheDuration) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(0, 40);
  auto c = config();
  c.max_duration_s = 0.0245;
  EstimatorLoop loop(est, c);
  const EstimatorSummary s = loop.run(io);
  EXPECT_EQ(s.end, EstimatorSummary::End::kDuration);
  // Frames 0..25 handled (the run ends after the frame at 25 ms), estimates at frames 0, 10 and 20.
  EXPECT_EQ(est.frames.size(), 26u);
  EXPECT_EQ(io.frames_left(), 15u);
  ASSERT_EQ(io.estimates.size(), 3u);
  for (uint64_t k = 0; k < 3; ++k) {
    EXPECT_EQ(io.estimates[k].seq(), k);
    EXPECT_EQ(io.estimates[k].stamp_ns(), k * kTickNs);
    EXPECT_EQ(io.estimates[k].method(), "mhe");
    EXPECT_EQ(io.estimates[k].solve_us(), 12u);
    ASSERT_EQ(io.estimates[k].x().size(), 2u);
    EXPECT_EQ(io.estimates[k].x()[0], static_cast<double>(10 * k + 1));  // frames added before the estimate
  }
  EXPECT_EQ(s.estimates, 3u);
  EXPECT_EQ(s.estimates_made, 3u);
  EXPECT_TRUE(io.events_with(hil::estimator::kHealthJoinedRunning).empty()) << "frame 0 is no join";
}

TEST(EstimatorLoop, SummaryJsonHasEveryCounter) {
  EstimatorSummary s;
  s.estimates = 1;
  s.frames_rejected = 2;
  s.inputs_rejected = 3;
  s.input_waits_timed_out = 4;
  s.estimates_not_sent_after_join = 5;
  s.outliers = 6;
  s.outliers_while_settling = 7;
  s.invalid_readings = 8;
  s.lost_frames = 9;
  EXPECT_EQ(s.to_json(),
            "{\"estimates\":1,\"frames_rejected\":2,\"inputs_rejected\":3,\"input_waits_timed_out\":4,"
            "\"estimates_not_sent_after_join\":5,\"outliers\":6,\"outliers_while_settling\":7,\"invalid_readings\":8,"
            "\"lost_frames\":9}");
}

TEST(EstimatorLoop, RejectsRatesThatAreNoWholeMultipleAndForceLimitsOfAnotherModel) {
  RecordingEstimator est;
  auto c = config();
  c.sensor_rate_hz = 1050.0;
  EXPECT_THROW(EstimatorLoop(est, c), std::invalid_argument);
  c.sensor_rate_hz = 50.0;  // fewer frames than estimates
  EXPECT_THROW(EstimatorLoop(est, c), std::invalid_argument);
  c = config();
  c.force_max_N = {100.0};
  EXPECT_THROW(EstimatorLoop(est, c), std::invalid_argument);
  EXPECT_EQ(EstimatorLoop::frames_per_estimate(1000.0, 100.0), 10);
  EXPECT_THROW(EstimatorLoop::frames_per_estimate(1000.0, 0.0), std::invalid_argument);
}

// ---- inputs: draining, source, expiry, lockstep wait -----------------------------------------------------

TEST(EstimatorLoop, DrainsEveryQueuedInputSoTheFrameGetsTheLatestOneStampedBeforeIt) {
  RecordingEstimator est;
  ScriptedIo io;
  // Five commands queued before the frames (stamps 0..4 ms, forces 0..4), then frames 0..6.
  for (uint64_t k = 0; k < 5; ++k) io.add_command(command(k * kFrameNs, static_cast<double>(k)));
  io.add_frames(0, 6);
  EstimatorLoop loop(est, config(InputSource::kCommand));
  loop.run(io);
  ASSERT_EQ(est.frames.size(), 7u);
  EXPECT_TRUE(est.frames[0].u_N.isZero()) << "nothing is stamped before frame 0";
  for (uint64_t s = 1; s <= 6; ++s)
    EXPECT_EQ(est.frames[s].u_N(0), static_cast<double>(std::min<uint64_t>(s - 1, 4))) << "frame " << s;
}

// Real time (InputTiming::kArrival): an input counts from its arrival on the frames' clock, as plant_sim applies
// it: a command (stamp 10 ms) that arrives after frame 12 from the next control tick (20 ms: frames 21 on), a
// measured state (stamp 0) that arrives after frame 4 from the next frame (5 ms: frames 6 on), the command of
// frame 0 from 0 (the start handshake). kStamp: from their stamp, for every frame handled after they arrived.
TEST(EstimatorLoop, ArrivalTimingCountsAnInputFromWhenItArrivedAsThePlantAppliesIt) {
  using std::chrono::microseconds;
  for (const auto timing : {InputTiming::kArrival, InputTiming::kStamp}) {
    const bool arrival = timing == InputTiming::kArrival;
    for (const auto source : {InputSource::kCommand, InputSource::kActuators}) {
      const bool cmd = source == InputSource::kCommand;
      RecordingEstimator est;
      ScriptedIo io;
      for (uint64_t f = 0; f <= 24; ++f) io.add_frame(frame(f), microseconds(1000 * f));
      if (cmd)
        io.add_command(command(10 * kFrameNs, 7.0), microseconds(12500));
      else
        io.add_state(actuator_state(0, 7.0), microseconds(4500));
      auto c = config(source);
      c.input_timing = timing;
      EstimatorLoop loop(est, c);
      loop.run(io);
      ASSERT_EQ(est.frames.size(), 25u);
      // The first frame whose interval has the force; the loop sees an input only with the frame after its
      // arrival (frame 13 for the command, 5 for the state), so with kStamp the frames before go without it.
      const uint64_t first = !arrival ? (cmd ? 13 : 5) : cmd ? 21 : 6;
      for (uint64_t f = 0; f <= 24; ++f)
        EXPECT_EQ(est.frames[f].u_N(0), f >= first ? 7.0 : 0.0) << (arrival ? "arrival" : "stamp") << " "
                                                                 << (cmd ? "command" : "state") << " frame " << f;
    }
  }
}

TEST(EstimatorLoop, ArrivalTimingTakesTheCommandOfFrameZeroFromZero) {
  RecordingEstimator est;
  ScriptedIo io;
  for (uint64_t f = 0; f <= 4; ++f) io.add_frame(frame(f), std::chrono::microseconds(1000 * f));
  io.add_command(command(0, 7.0), std::chrono::microseconds(500));
  auto c = config(InputSource::kCommand);
  c.input_timing = InputTiming::kArrival;
  EstimatorLoop loop(est, c);
  loop.run(io);
  ASSERT_EQ(est.frames.size(), 5u);
  for (uint64_t f = 1; f <= 4; ++f) EXPECT_EQ(est.frames[f].u_N(0), 7.0) << f;
}

TEST(EstimatorLoop, AutoSourceUsesCommandsUntilAnActuatorStateArrivesThenOnlyActuatorStates) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_command(command(0, 1.0));
  io.add_frames(0, 5);
  // The cylinders' measured forces appear while frame 6 is on its way; a newer command too.
  io.add_state(actuator_state(0, 7.0), 10ms);
  io.add_command(command(5 * kFrameNs, 2.0), 10ms);
  io.add_frames(6, 8, 10ms);
  EstimatorLoop loop(est, config(InputSource::kAuto));
  loop.run(io);
  ASSERT_EQ(est.frames.size(), 9u);
  for (int s = 1; s <= 5; ++s) EXPECT_EQ(est.frames[static_cast<size_t>(s)].u_N(0), 1.0) << "frame " << s;
  for (int s = 6; s <= 8; ++s) EXPECT_EQ(est.frames[static_cast<size_t>(s)].u_N(0), 7.0) << "frame " << s;
}

TEST(EstimatorLoop, AnExpiredCommandIsZeroForceAsInThePlant) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_command(command(0, 3.0, 15 * kFrameNs));  // valid until 15 ms: ticks 0 and 10 apply it, tick 20 does not
  io.add_frames(0, 25);
  EstimatorLoop loop(est, config(InputSource::kCommand));
  loop.run(io);
  ASSERT_EQ(est.frames.size(), 26u);
  for (int s = 1; s <= 20; ++s) EXPECT_EQ(est.frames[static_cast<size_t>(s)].u_N(0), 3.0) << "frame " << s;
  for (int s = 21; s <= 25; ++s) EXPECT_TRUE(est.frames[static_cast<size_t>(s)].u_N.isZero()) << "frame " << s;
}

TEST(EstimatorLoop, LockstepWaitsForTheInputOfTheFramesTickAndCountsAWaitThatTimesOut) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_command(command(0, 1.0));
  io.add_frames(0, 21);
  io.add_command(command(kTickNs, 2.0), 30ms);   // the answer of tick 10 arrives late, within the wait
  io.add_command(command(2 * kTickNs, 3.0), 5s);  // the answer of tick 20 far too late
  EstimatorLoop loop(est, config(InputSource::kCommand, /*input_wait_ms=*/50.0));
  const auto s = loop.run(io);
  ASSERT_EQ(est.frames.size(), 22u);
  for (int f = 1; f <= 10; ++f) EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(0), 1.0) << "frame " << f;
  // Frames 11..20 belong to tick 10: they waited for its command instead of using the older one.
  for (int f = 11; f <= 21; ++f) EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(0), 2.0) << "frame " << f;
  EXPECT_EQ(s.input_waits_timed_out, 1u) << "only frame 21 (tick 20) waited in vain";
  // Tick 0 had its command (stamp 0) before its estimate: answered already (restart rule), so not sent.
  EXPECT_EQ(s.estimates_not_sent_after_join, 1u);
  EXPECT_EQ(s.estimates, 2u);
}

// Two gateways (actuator_gw --interface), one cylinder each: a stamp's input is the merge of both parts; when
// one gateway's part does not come, the stamp's input after the gateway timeout has 0 N for its cylinder (as
// plant_sim applies it), and the next stamp does not wait for it.
TEST(EstimatorLoop, TheInputOfSeveralGatewaysIsTheirMergeAndAMissingGatewaysCylinderIsZero) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_state(part(0, 0, 1.0));
  io.add_state(part(0, 1, 2.0), 1ms);
  io.add_frames(0, 10, 1ms);
  io.add_state(part(kTickNs, 0, 3.0), 2ms);  // tick 10: the second gateway's part never comes
  io.add_frames(11, 20, 2ms);
  io.add_state(part(2 * kTickNs, 0, 4.0), 300ms);  // tick 20: the first gateway alone completes it
  io.add_frames(21, 22, 300ms);
  auto c = config(InputSource::kActuators, /*input_wait_ms=*/1000.0);
  c.gateway_timeout_ms = 100.0;
  EstimatorLoop loop(est, c);
  const auto s = loop.run(io);
  ASSERT_EQ(est.frames.size(), 23u);
  for (int f = 1; f <= 10; ++f) {
    EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(0), 1.0) << "frame " << f;
    EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(1), 2.0) << "frame " << f;
  }
  for (int f = 11; f <= 20; ++f) {
    EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(0), 3.0) << "frame " << f;
    EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(1), 0.0) << "frame " << f << ": its gateway's part is missing";
  }
  EXPECT_EQ(est.frames[21].u_N(0), 4.0);
  EXPECT_EQ(s.input_waits_timed_out, 0u) << "the gateway timeout (100 ms) ends the wait, not the input wait (1 s)";
  EXPECT_EQ(s.inputs_rejected, 0u);
  EXPECT_LT(io.published_at.back() - std::chrono::steady_clock::time_point{}, 500ms) << "tick 20 did not wait again";
}

// In real time (arrival timing) two gateways' parts never share a stamp (each its own SYNC's): each cylinder's
// newest entry is the input from its arrival on (NewestActuatorState, as plant_sim merges in real time); the
// merge by stamp would have waited for a second part of the same stamp until the gateway timeout.
TEST(EstimatorLoop, InRealTimeSeveralGatewaysPartsOfOtherStampsMergeByCylinder) {
  using std::chrono::microseconds;
  RecordingEstimator est;
  ScriptedIo io;
  for (uint64_t f = 0; f <= 16; ++f) io.add_frame(frame(f), microseconds(1000 * f));
  io.add_state(part(3'100'000, 0, 1.0), microseconds(3500));  // gateway 0's SYNC 3.1 ms after the tick
  io.add_state(part(7'400'000, 1, 2.0), microseconds(7800));  // gateway 1's, 7.4 ms
  io.add_state(part(13'100'000, 0, 5.0), microseconds(13500));
  auto c = config(InputSource::kActuators, /*input_wait_ms=*/1000.0);
  c.input_timing = InputTiming::kArrival;
  c.gateway_timeout_ms = 1000.0;
  EstimatorLoop loop(est, c);
  loop.run(io);
  ASSERT_EQ(est.frames.size(), 17u);
  // Each part counts from about its arrival (ArrivalTiming... above), the other cylinder's newest entry kept.
  EXPECT_TRUE(est.frames[2].u_N.isZero());
  EXPECT_EQ(est.frames[6].u_N(0), 1.0);
  EXPECT_EQ(est.frames[6].u_N(1), 0.0);
  EXPECT_EQ(est.frames[11].u_N(0), 1.0);
  EXPECT_EQ(est.frames[11].u_N(1), 2.0);
  EXPECT_EQ(est.frames[16].u_N(0), 5.0);
  EXPECT_EQ(est.frames[16].u_N(1), 2.0);
}

TEST(EstimatorLoop, RejectedInputsAreReportedAndNeverUsed) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_command(command(0, 1.0));
  auto over = command(kFrameNs, 150.0);  // beyond force_max_N = 100 N
  io.add_command(over);
  auto nan = command(2 * kFrameNs, 1.0);
  nan.force_N({std::numeric_limits<double>::quiet_NaN(), 1.0});
  io.add_command(nan);
  auto bad_state = actuator_state(0, 5.0);
  bad_state.stroke_m({0.0});  // wrong length
  io.add_state(bad_state);
  io.add_frames(0, 5);
  EstimatorLoop loop(est, config(InputSource::kAuto));
  const auto s = loop.run(io);
  EXPECT_EQ(s.inputs_rejected, 3u);
  // One count for both topics: the first rejection is reported, the next ones only counted (until the 101st).
  const auto events = io.events_with(hil::estimator::kHealthInputRejected);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_TRUE(contains(events[0].text(), "actuators/state rejected: ")) << events[0].text();
  ASSERT_EQ(est.frames.size(), 6u);
  for (int f = 1; f <= 5; ++f) EXPECT_EQ(est.frames[static_cast<size_t>(f)].u_N(0), 1.0) << "frame " << f;
}

// ---- frames: rejects, gaps, duplicates, invalid readings ------------------------------------------------

TEST(EstimatorLoop, RejectedFramesAreSkippedAndReportedTheFirstAndEveryHundredthTime) {
  RecordingEstimator est;
  ScriptedIo io;
  for (uint64_t s = 0; s < 150; ++s) {
    auto f = frame(s);
    f.values({1.0});  // wrong length
    io.add_frame(f);
  }
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.frames_rejected, 150u);
  EXPECT_TRUE(est.frames.empty());
  const auto events = io.events_with(hil::estimator::kHealthFrameRejected);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_TRUE(contains(events[0].text(), "(1 so far)")) << events[0].text();
  EXPECT_TRUE(contains(events[1].text(), "(101 so far)")) << events[1].text();
  EXPECT_EQ(events[1].severity(), hil::msg::SEVERITY_ERROR);
}

TEST(EstimatorLoop, LostFramesAreFilledWithInvalidFramesAndDuplicatesDropped) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_command(command(0, 4.0));
  io.add_frames(0, 4);
  io.add_frames(8, 10);     // 5, 6, 7 lost
  io.add_frame(frame(10));  // a duplicate
  io.add_frame(frame(3));   // an old one
  io.add_frames(11, 120);
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.lost_frames, 3u);
  ASSERT_EQ(est.frames.size(), 121u) << "one frame per seq 0..120: the gap filled, duplicate and old one dropped";
  for (int g = 5; g <= 7; ++g) {
    const auto& f = est.frames[static_cast<size_t>(g)];
    EXPECT_TRUE(f.y.isZero());
    EXPECT_EQ(f.valid, std::vector<bool>(kSensors, false)) << "frame " << g;
    EXPECT_EQ(f.u_N(0), 4.0) << "the gap carries the input of the frame after it";
  }
  EXPECT_EQ(est.frames[8].valid, std::vector<bool>(kSensors, true));
  EXPECT_EQ(est.frames[8].y(0), 1.0);
  // One warning for the dropout, one info after kRecoveryFrames fully valid frames (8..107).
  const auto invalid = io.events_with(hil::estimator::kHealthSensorsInvalid);
  ASSERT_EQ(invalid.size(), 1u);
  EXPECT_TRUE(contains(invalid[0].text(), "3 plant/sensors frames lost before frame 8")) << invalid[0].text();
  EXPECT_EQ(invalid[0].stamp_ns(), 8 * kFrameNs);
  const auto valid = io.events_with(hil::estimator::kHealthSensorsValid);
  ASSERT_EQ(valid.size(), 1u);
  EXPECT_EQ(valid[0].stamp_ns(), (8 + hil::estimator::kRecoveryFrames - 1) * kFrameNs);
  EXPECT_TRUE(contains(valid[0].text(), "0 invalid readings and 3 lost frames so far")) << valid[0].text();
  // Estimates at every tenth seq, the gap included: 10, ..., 120 (tick 0's was answered by the command at
  // stamp 0 already: the restart rule).
  ASSERT_EQ(io.estimates.size(), 12u);
  EXPECT_EQ(io.estimates.front().seq(), 1u);
  EXPECT_EQ(io.estimates.back().seq(), 12u);
}

TEST(EstimatorLoop, InvalidAndNonFiniteReadingsAreIgnoredAndReportedOnceWithTheFirstSensorName) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(0, 3);
  auto f = frame(4);
  f.values({1.0, 1.0, std::numeric_limits<double>::quiet_NaN()});
  f.valid({true, false, false});  // the NaN is flagged invalid too (a valid NaN is a rejected frame)
  io.add_frame(f);
  auto g = frame(5);
  g.valid({true, true, false});
  io.add_frame(g);
  io.add_frames(6, 8);
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  ASSERT_EQ(est.frames.size(), 9u);
  EXPECT_EQ(est.frames[4].valid, (std::vector<bool>{true, false, false}));
  EXPECT_EQ(est.frames[4].y(2), 0.0);
  EXPECT_EQ(est.frames[5].valid, (std::vector<bool>{true, true, false}));
  EXPECT_EQ(s.invalid_readings, 3u);
  const auto invalid = io.events_with(hil::estimator::kHealthSensorsInvalid);
  ASSERT_EQ(invalid.size(), 1u) << "one event per dropout, not per frame";
  EXPECT_TRUE(contains(invalid[0].text(), "2 of 3 readings invalid in frame 4")) << invalid[0].text();
  EXPECT_TRUE(contains(invalid[0].text(), "first: s1")) << invalid[0].text();
  EXPECT_TRUE(io.events_with(hil::estimator::kHealthSensorsValid).empty()) << "fewer than kRecoveryFrames valid frames";
}

// ---- join and restart ------------------------------------------------------------------------------------

TEST(EstimatorLoop, RestartWaitsForTheCommandHistoryAndDoesNotResendAnsweredTicks) {
  RecordingEstimator est;
  ScriptedIo io;
  // A restarted estimator: the plant's recent frames 100..140 are there at once; the mpc's commands of ticks
  // 0..130 ms (its history) only arrive from 1 s of wall time on (discovery), 10 ms apart.
  io.add_frames(100, 140);
  for (uint64_t k = 0; k <= 13; ++k) io.add_command(command(k * kTickNs, 1.0), 1s + k * 10ms);
  // The loop then goes on: the answer of tick 140 and the frames after it.
  io.add_command(command(14 * kTickNs, 2.0), 5s);
  io.add_frames(141, 160, 5s);
  EstimatorLoop loop(est, config(InputSource::kCommand, /*input_wait_ms=*/50.0));
  const auto s = loop.run(io);
  // The estimates of 100..130 ms were answered by the mpc already: computed, not sent. 140 is the first sent.
  EXPECT_EQ(s.estimates_not_sent_after_join, 4u);
  EXPECT_EQ(s.estimates_made, 7u);
  ASSERT_EQ(io.estimates.size(), 3u);
  EXPECT_EQ(io.estimates[0].seq(), 14u);
  EXPECT_EQ(io.estimates[1].seq(), 15u);
  EXPECT_EQ(io.estimates[2].seq(), 16u);
  // The join ended kJoinHistoryQuiet after the last command of the history (1.13 s), not after kJoinWait.
  EXPECT_GE(io.published_at[0], Clock::time_point(1130ms + hil::estimator::kJoinHistoryQuiet));
  EXPECT_LT(io.published_at[0], Clock::time_point(1300ms));
  const auto joined = io.events_with(hil::estimator::kHealthJoinedRunning);
  ASSERT_EQ(joined.size(), 1u);
  EXPECT_EQ(joined[0].stamp_ns(), 14 * kTickNs);
  EXPECT_EQ(joined[0].severity(), hil::msg::SEVERITY_WARNING);
  EXPECT_TRUE(contains(joined[0].text(), "first estimate at t = 0.140000 s after 41 frames from frame 100 (4 estimates"))
      << joined[0].text();
  // Frames 141..150 use the answer of tick 140 (they waited for it: no timeout).
  EXPECT_EQ(est.frames.back().u_N(0), 2.0);
}

TEST(EstimatorLoop, OnceAnEstimateIsPublishedEveryLaterOneIsEvenIfCommandsAreAhead) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(0, 10);
  // A command stamped ahead of every frame (a bogus or far-ahead stamp) after the first estimate was sent.
  io.add_command(command(50 * kTickNs, 1.0, 60 * kTickNs), 10ms);
  io.add_frames(11, 30, 10ms);
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.estimates_not_sent_after_join, 0u);
  EXPECT_EQ(io.estimates.size(), 4u);  // 0, 10, 20, 30
}

TEST(EstimatorLoop, JoiningWithoutAnyCommandGivesUpAfterTheJoinWait) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(100, 110);  // no mpc at all
  EstimatorLoop loop(est, config(InputSource::kCommand, /*input_wait_ms=*/50.0));
  const auto s = loop.run(io);
  ASSERT_EQ(io.estimates.size(), 2u);
  EXPECT_EQ(io.estimates[0].seq(), 10u);
  // kJoinWait of wall time, then frame 100's own input wait (50 ms) timed out.
  EXPECT_GE(io.published_at[0], Clock::time_point(hil::estimator::kJoinWait + 50ms));
  EXPECT_LT(io.published_at[0], Clock::time_point(hil::estimator::kJoinWait + 100ms));
  EXPECT_EQ(s.input_waits_timed_out, 11u) << "every frame waited for a force in vain";
  const auto joined = io.events_with(hil::estimator::kHealthJoinedRunning);
  ASSERT_EQ(joined.size(), 1u);
  EXPECT_TRUE(contains(joined[0].text(), "(0 estimates of ticks the mpc had answered not sent)")) << joined[0].text();
}

TEST(EstimatorLoop, WithoutTheLockstepWaitAJoinDoesNotWait) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(100, 110);
  io.add_command(command(10 * kTickNs, 1.0), 1s);  // would suppress estimate 100 if the loop waited for it
  EstimatorLoop loop(est, config(InputSource::kCommand, /*input_wait_ms=*/0.0));
  const auto s = loop.run(io);
  EXPECT_EQ(s.estimates_not_sent_after_join, 0u);
  ASSERT_FALSE(io.estimates.empty());
  EXPECT_EQ(io.estimates[0].seq(), 10u);
  EXPECT_EQ(io.published_at[0], Clock::time_point{});
}

// ---- outliers, model check -------------------------------------------------------------------------------

TEST(EstimatorLoop, OutliersWhileSettlingAreCountedNotReportedAndLaterOnesAreRateLimited) {
  RecordingEstimator est;
  est.outliers_per_estimate = 2;
  ScriptedIo io;
  io.add_frames(0, 400);  // 41 estimates, 20 of them while settling
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.outliers, 82u);
  EXPECT_EQ(s.outliers_while_settling, 40u);
  const auto events = io.events_with(hil::estimator::kHealthOutliers);
  // Estimate 21 (t = 0.2 s) is the first reported, then at most one per 0.1 s: 0.3 s and 0.4 s.
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].stamp_ns(), 200 * kFrameNs);
  EXPECT_EQ(events[1].stamp_ns(), 300 * kFrameNs);
  EXPECT_EQ(events[2].stamp_ns(), 400 * kFrameNs);
  EXPECT_TRUE(contains(events[0].text(), "(worst: s1 at 30 sigma); 2 since the start-up")) << events[0].text();
  EXPECT_TRUE(contains(events[2].text(), "; 42 since the start-up")) << events[2].text();
}

TEST(EstimatorLoop, AModelMismatchStopsAtOnceWithAFatalEvent) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(0, 30);
  io.mismatch_after_polls = 5;  // model/info arrives after five frames
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.end, EstimatorSummary::End::kModelMismatch);
  EXPECT_EQ(est.frames.size(), 5u);
  EXPECT_EQ(io.frames_left(), 26u);
  ASSERT_FALSE(io.events.empty());
  const auto& last = io.events.back();
  EXPECT_EQ(last.code(), hil::estimator::kHealthModelMismatch);
  EXPECT_EQ(last.severity(), hil::msg::SEVERITY_FATAL);
  EXPECT_EQ(last.source(), "estimator");
  EXPECT_EQ(last.text(), "model/info: matrix hash differs; estimator stops");
}

TEST(EstimatorLoop, EndsWhenStopIsRequested) {
  RecordingEstimator est;
  ScriptedIo io;
  io.add_frames(0, 12);
  EstimatorLoop loop(est, config());
  const auto s = loop.run(io);
  EXPECT_EQ(s.end, EstimatorSummary::End::kStopped);
  EXPECT_EQ(est.frames.size(), 13u);
  EXPECT_EQ(s.estimates, 2u);
}

}  // namespace
