// hil-rogue: a rogue publisher for the fault scenarios (docs/launcher.md, "Fault scenarios: sensors, processes and
// topics"). It joins the scenario's DDS domain like every process (HIL_DOMAIN_ID, HIL_DDS_PROFILES,
// HIL_DDS_PARTICIPANT_PROFILE), reads model/info for the sizes and force limits, follows plant/truth until the
// simulation time reaches --at-s, then publishes a burst of --count bad samples on --topic, one for each of
// --count consecutive control ticks, each stamped with its tick: exactly where a lockstep plant (or the mpc,
// or the estimator) takes the real sample of the tick, so each bad sample competes with the real one and
// must be rejected by its reader's check (idl/sample_checks.hpp) with a health event, never used. It logs every sample it sent, with units,
// and exits 0 (2 bad arguments, 5 model/info never came, or it was stopped or timed out before the whole burst).
//
// Winning the race in lockstep: plant_sim takes the FIRST command stamped with its tick, the mpc answers the
// first estimate of a tick, and both drop a sample of another tick without checking it. Measured: a bad
// command sent for tick k when plant/truth k appears loses to the real one (the estimator and the mpc answer
// within a few ms); one sent for tick k+1 when the real command of tick k appears may reach the plant before
// that real one and is dropped as not yet due. So on mpc/command and estimator/state the rogue waits for a
// sensor frame after tick k (seq = k r + j, j >= 1, r frames per tick; the newest it has, so that a rogue
// whose DDS delivery fell behind on a loaded machine does not aim at a tick the plant has passed):
// plant_sim publishes it only after it has taken the command of tick k (so the mpc has taken estimate k),
// and with --on-fault only for a tick after the trigger's stamp. Then it sends the whole burst at once,
// stamped k+1, k+2, ..., k+count. Only the first can still lose (the real sample of k+1 needs r - 1 more
// frames, an estimate and a solve, and a loaded machine may be that fast while the rogue waits for the CPU);
// the others are queued in front of the real samples of their ticks, which do not exist yet, so they are
// taken first. (The mpc answers a bad estimate of a future tick at once with its previous command and then
// ignores the real estimate of that tick as old: count ticks of held command.)
// On plant/sensors every frame is checked whatever its order, and the rogue sends its frame for tick k on
// plant/truth k. (With one frame per tick, r = 1, the rogue falls back to plant/truth k for tick k: racy.)
//
//   hil-rogue --topic mpc/command --kind all --at-s 0.3 --count 3
//   hil-rogue --topic mpc/command --kind all --on-fault rogue_command   # when the launcher's [[fault]] with
//                                                                       # target "rogue_command" arrives
//
// --on-fault NAME: the burst starts at the first tick >= --at-s after a FaultCommand with target NAME arrived
// on system/fault (any kind; a scenario's [[fault]] that no other process acts on): hil-launch's
// health_event_after_fault then measures the rejections from the moment the burst was triggered. The
// launcher injects asynchronously to a lockstep loop (measured: 1 to 14 ticks after at_s), so a marker at a
// fixed time beside a burst at a fixed time is no reference.
//
// Kinds per topic (entry 0 is the one spoiled; the rest is a plausible sample: zeros, or the true state):
//   mpc/command      nan: force_N[0] = NaN; wrong-length: n_actuators + 1 forces; out-of-range: force_N[0] =
//                    --range-factor x its limit (model/info force_max_N)
//   estimator/state  nan: x[0] = NaN; wrong-length: n_state - 1 entries; out-of-range: std_dev[0] = -1
//   plant/sensors    nan: values[0] = NaN flagged valid; wrong-length: n_sensors - 1 values; out-of-range:
//                    values[0] = +infinity flagged valid
// `all` cycles nan, wrong-length, out-of-range. The rogue's samples carry seq = kRogueSeqBase + i so that a
// record shows which samples were its own.
//
// The command writer is created only after the first plant/truth sample: plant_sim's lockstep starts when its
// force topic has a writer, and the rogue's must not stand in for the mpc's.
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/registry.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"
#include "idl/sample_checks.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

constexpr uint64_t kRogueSeqBase = 1000000000ULL;  // seq of the rogue's samples: kRogueSeqBase + i
constexpr auto kPoll = std::chrono::milliseconds(50);
constexpr int kExitArguments = hil::exit_code::kUsage;       // idl/registry.hpp
constexpr int kExitNoPlant = hil::exit_code::kPeersMissing;

enum class Kind { kNan, kWrongLength, kOutOfRange };
const char* kind_name(Kind k) {
  switch (k) {
    case Kind::kNan: return "nan";
    case Kind::kWrongLength: return "wrong-length";
    case Kind::kOutOfRange: return "out-of-range";
  }
  return "?";
}

std::string vec_head(const std::vector<double>& v, const char* unit) {
  std::string s = "[" + std::to_string(v.size()) + " entries; [0] = ";
  s += v.empty() ? std::string("-") : (std::isnan(v[0]) ? std::string("NaN") : std::to_string(v[0]));
  return s + " " + unit + "]";
}

// The rogue's writer on one topic: builds and publishes a bad sample of a kind for a tick.
class RoguePublisher {
 public:
  virtual ~RoguePublisher() = default;
  // Publishes the bad sample; returns one log line describing it (with units).
  virtual std::string send(Kind kind, uint64_t stamp_ns, const hil::msg::PlantTruth& truth, uint64_t seq) = 0;
  virtual int matched() const = 0;
  virtual bool flush(std::chrono::milliseconds timeout) const = 0;
};

template <class T>
class TypedRogue : public RoguePublisher {
 public:
  TypedRogue(hil::dds::Participant& p, std::string_view topic) : writer_(p, topic) {}
  int matched() const override { return writer_.matched(); }
  bool flush(std::chrono::milliseconds timeout) const override { return writer_.wait_for_acknowledgments(timeout); }

 protected:
  hil::dds::Writer<T> writer_;
};

class CommandRogue final : public TypedRogue<hil::msg::ActuatorCommand> {
 public:
  CommandRogue(hil::dds::Participant& p, const hil::msg::ModelInfo& info, double range_factor)
      : TypedRogue(p, hil::dds::topics::kCommand), info_(info), range_factor_(range_factor) {}
  std::string send(Kind kind, uint64_t stamp_ns, const hil::msg::PlantTruth&, uint64_t seq) override {
    const size_t n = info_.force_max_N().size();
    std::vector<double> f(n, 0.0);
    if (kind == Kind::kNan) f[0] = std::numeric_limits<double>::quiet_NaN();
    if (kind == Kind::kWrongLength) f.assign(n + 1, 0.0);
    if (kind == Kind::kOutOfRange) f[0] = range_factor_ * info_.force_max_N()[0];
    hil::msg::ActuatorCommand c;
    c.stamp_ns(stamp_ns);
    c.seq(seq);
    c.force_N(f);
    c.valid_until_ns(stamp_ns + 2 * hil::dds::s_to_stamp(info_.control_period_s()));
    writer_.write(c);
    std::string why = check(c).value_or("passes the check (!)");
    return "force_N " + vec_head(f, "N") + ", limit " + std::to_string(info_.force_max_N()[0]) + " N; " + why;
  }

 private:
  std::optional<std::string> check(const hil::msg::ActuatorCommand& c) const {
    return hil::dds::check_actuator_command(c, info_.force_max_N());
  }
  hil::msg::ModelInfo info_;
  double range_factor_;
};

class EstimateRogue final : public TypedRogue<hil::msg::StateEstimate> {
 public:
  EstimateRogue(hil::dds::Participant& p, const hil::msg::ModelInfo& info)
      : TypedRogue(p, hil::dds::topics::kEstimate), info_(info) {}
  std::string send(Kind kind, uint64_t stamp_ns, const hil::msg::PlantTruth& truth, uint64_t seq) override {
    std::vector<double> x = truth.x();  // the true state: plausible apart from the spoiled entry
    x.resize(info_.n_state(), 0.0);
    std::vector<double> sd(x.size(), 0.0);
    if (kind == Kind::kNan) x[0] = std::numeric_limits<double>::quiet_NaN();
    if (kind == Kind::kWrongLength) x.resize(x.size() - 1), sd.resize(x.size());
    if (kind == Kind::kOutOfRange) sd[0] = -1.0;
    hil::msg::StateEstimate e;
    e.stamp_ns(stamp_ns);
    e.seq(seq);
    e.x(x);
    e.std_dev(sd);
    e.method("rogue");
    writer_.write(e);
    const auto why = hil::dds::check_state_estimate(e, info_.n_state());
    return "x " + vec_head(x, "(SI)") + ", std_dev[0] = " + std::to_string(sd.empty() ? 0.0 : sd[0]) + "; " +
           why.value_or("passes the check (!)");
  }

 private:
  hil::msg::ModelInfo info_;
};

class SensorRogue final : public TypedRogue<hil::msg::SensorFrame> {
 public:
  SensorRogue(hil::dds::Participant& p, const hil::msg::ModelInfo& info)
      : TypedRogue(p, hil::dds::topics::kSensors), info_(info) {}
  std::string send(Kind kind, uint64_t stamp_ns, const hil::msg::PlantTruth&, uint64_t) override {
    std::vector<double> v(info_.n_sensors(), 0.0);
    if (kind == Kind::kNan) v[0] = std::numeric_limits<double>::quiet_NaN();
    if (kind == Kind::kWrongLength) v.resize(v.size() - 1);
    if (kind == Kind::kOutOfRange) v[0] = std::numeric_limits<double>::infinity();
    hil::msg::SensorFrame f;
    f.stamp_ns(stamp_ns);
    // The seq of the real frame at this stamp: the estimator must reject ours by its check, not by its seq.
    f.seq(static_cast<uint64_t>(std::llround(hil::dds::stamp_to_s(stamp_ns) / info_.sensor_period_s())));
    f.values(v);
    f.valid(std::vector<bool>(v.size(), true));
    writer_.write(f);
    const auto why = hil::dds::check_sensor_frame(f, info_.n_sensors());
    return "frame seq " + std::to_string(f.seq()) + ", values " + vec_head(v, "(sensor units)") + " flagged valid; " +
           why.value_or("passes the check (!)");
  }

 private:
  hil::msg::ModelInfo info_;
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hil-rogue: publishes a burst of bad samples on a topic once plant/truth reaches a time"};
  std::string topic = "mpc/command";
  std::string kind_arg = "all";
  double at_s = 0.0;
  int count = 3;
  double range_factor = 10.0;
  double timeout_s = 300.0;
  bool json = false;
  app.add_option("--topic", topic, "topic to spoil")
      ->check(CLI::IsMember({"mpc/command", "estimator/state", "plant/sensors"}));
  app.add_option("--kind", kind_arg, "bad sample: nan | wrong-length | out-of-range | all (cycles the three)")
      ->check(CLI::IsMember({"nan", "wrong-length", "out-of-range", "all"}));
  std::string on_fault;
  app.add_option("--at-s", at_s, "simulation time (plant/truth) of the first bad sample, s")
      ->check(CLI::Range(0.0, 1e9));
  app.add_option("--count", count, "bad samples in the burst, one per control tick")->check(CLI::PositiveNumber);
  app.add_option("--range-factor", range_factor, "out-of-range mpc/command: force_N[0] = this x its limit")
      ->check(CLI::Range(1.0 + 1e-9, 1e12));
  app.add_option("--timeout-s", timeout_s, "give up (exit 5) when the plant has not reached --at-s after this wall time")
      ->check(CLI::PositiveNumber);
  app.add_option("--on-fault", on_fault,
                 "start only after a FaultCommand with this target arrived on system/fault (and t >= --at-s)");
  app.add_flag("--json", json, "print a summary JSON object as the last line of stdout");
  hil::dds::ParticipantOptions participant_options;
  app.add_option("--dds-profiles", participant_options.profiles_file,
                 "QoS profiles file (default: HIL_DDS_PROFILES, deploy/dds/profiles.xml)");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  if (app.count("--at-s") == 0 && on_fault.empty()) {
    std::cerr << "--at-s / --on-fault: give the time of the burst (--at-s T), its trigger (--on-fault TARGET) or "
                 "both\n";
    return kExitArguments;
  }
  std::vector<Kind> kinds;
  if (kind_arg == "nan" || kind_arg == "all") kinds.push_back(Kind::kNan);
  if (kind_arg == "wrong-length" || kind_arg == "all") kinds.push_back(Kind::kWrongLength);
  if (kind_arg == "out-of-range" || kind_arg == "all") kinds.push_back(Kind::kOutOfRange);

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    hil::dds::Participant participant("rogue", participant_options);
    hil::dds::Reader<hil::msg::ModelInfo> info_reader(participant, hil::dds::topics::kModelInfo);
    hil::dds::Reader<hil::msg::PlantTruth> truth(participant, hil::dds::topics::kTruth);
    std::unique_ptr<hil::dds::Reader<hil::msg::FaultCommand>> faults;
    if (!on_fault.empty())
      faults = std::make_unique<hil::dds::Reader<hil::msg::FaultCommand>>(participant, hil::dds::topics::kFault);
    bool armed = on_fault.empty();
    uint64_t trigger_stamp = 0;  // the --on-fault trigger's stamp: no burst for a tick at or before it
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    const auto timed_out = [&] { return std::chrono::steady_clock::now() > give_up; };

    hil::msg::ModelInfo info;
    bool have_info = false;
    while (!g_stop && !timed_out() && !have_info) {
      if (info_reader.take(info, kPoll)) {
        if (auto why = hil::dds::check_model_info(info)) {
          spdlog::warn("rogue: model/info ignored: {}", *why);
        } else {
          have_info = true;
        }
      }
    }
    if (!have_info) {
      if (g_stop) {
        spdlog::error("rogue: stopped before model/info came; no bad sample sent");
        return kExitNoPlant;
      }
      spdlog::error("rogue: no valid model/info within {} s (is plant_sim running on domain {}?)", timeout_s,
                    participant.domain_id());
      return kExitNoPlant;
    }
    spdlog::info("rogue: model '{}': {} actuators (limit {} N on the first), {} states, {} sensors; {} x '{}' on {} "
                 "from t = {} s",
                 info.building_name(), info.force_max_N().size(), info.force_max_N()[0], info.n_state(),
                 info.n_sensors(), count, kind_arg, topic, at_s);

    // The trigger for mpc/command and estimator/state: the first sensor frame after tick k (see the file comment).
    const uint64_t period_ns = hil::dds::s_to_stamp(info.control_period_s());
    const auto frames_per_tick =
        static_cast<uint64_t>(std::llround(info.control_period_s() / info.sensor_period_s()));
    std::unique_ptr<hil::dds::Reader<hil::msg::SensorFrame>> frames;
    if (topic != "plant/sensors" && frames_per_tick >= 2)
      frames = std::make_unique<hil::dds::Reader<hil::msg::SensorFrame>>(participant, hil::dds::topics::kSensors);

    std::unique_ptr<RoguePublisher> rogue;
    int sent = 0;
    uint64_t last_truth_stamp = 0, last_target = 0;
    bool any_truth = false, any_target = false;
    double first_s = -1, last_s = -1;
    hil::msg::PlantTruth t, newest;
    while (!g_stop && sent < count) {
      if (timed_out()) {
        spdlog::error("rogue: plant/truth did not reach t = {} s within {} s wall (last t = {} s); {} of {} sent",
                      at_s, timeout_s, hil::dds::stamp_to_s(last_truth_stamp), sent, count);
        return kExitNoPlant;
      }
      bool new_truth = false;
      while (truth.take(t, any_truth ? std::chrono::milliseconds(0) : kPoll)) {
        if (any_truth && t.stamp_ns() <= last_truth_stamp) continue;  // history or duplicate
        any_truth = new_truth = true;
        last_truth_stamp = t.stamp_ns();
        newest = t;
      }
      if (!any_truth) continue;
      if (!rogue) {
        // After the first truth sample: the plant has started with the real writers (see the file comment).
        if (topic == "mpc/command") rogue = std::make_unique<CommandRogue>(participant, info, range_factor);
        else if (topic == "estimator/state") rogue = std::make_unique<EstimateRogue>(participant, info);
        else rogue = std::make_unique<SensorRogue>(participant, info);
      }
      std::optional<uint64_t> target;
      if (frames) {
        // The newest frame k r + j (j >= 1) of the current tick -> tick k + 1. Every queued frame is taken, so
        // that a rogue that fell behind (a loaded machine delays its DDS delivery) aims at the plant's tick of
        // now, not at one of its backlog, which the plant has passed and would drop unchecked.
        hil::msg::SensorFrame f;
        std::optional<uint64_t> newest_seq;
        for (auto wait = std::chrono::milliseconds(2); frames->take(f, wait); wait = std::chrono::milliseconds(0))
          newest_seq = f.seq();
        if (newest_seq && *newest_seq % frames_per_tick >= 1) {
          const uint64_t tick_after = (*newest_seq / frames_per_tick + 1) * period_ns;
          if (tick_after > last_truth_stamp) target = tick_after;
        }
      } else if (new_truth) {
        target = last_truth_stamp;
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      if (!armed) {
        hil::msg::FaultCommand fc;
        while (faults->take(fc)) {
          if (fc.target() != on_fault) continue;
          armed = true;
          // The trigger's stamp is where the launcher saw the simulation when it sent it: the plant is at least
          // there, so a burst for an earlier tick would be dropped unchecked. The burst waits for a later tick.
          trigger_stamp = fc.stamp_ns();
          spdlog::info("rogue: triggered by FaultCommand '{}' on {} (stamp t = {:.3f} s; plant at t = {:.3f} s)",
                       fc.kind(), fc.target(), hil::dds::stamp_to_s(fc.stamp_ns()),
                       hil::dds::stamp_to_s(last_truth_stamp));
        }
        if (!armed) continue;
      }
      if (!target || (any_target && *target <= last_target) || *target <= trigger_stamp) continue;
      const double target_s = hil::dds::stamp_to_s(*target);
      if (target_s + 1e-9 < at_s) continue;
      any_target = true;
      last_target = *target;
      // mpc/command, estimator/state: the whole burst at once, for ticks k+1 .. k+count (see the file comment);
      // plant/sensors: one frame per tick, on plant/truth.
      const int now_count = frames ? count - sent : 1;
      for (int i = 0; i < now_count; ++i) {
        const uint64_t stamp = *target + static_cast<uint64_t>(i) * period_ns;
        const double stamp_s = hil::dds::stamp_to_s(stamp);
        const Kind kind = kinds[static_cast<size_t>(sent) % kinds.size()];
        const std::string what = rogue->send(kind, stamp, newest, kRogueSeqBase + static_cast<uint64_t>(sent));
        if (sent == 0) first_s = stamp_s;
        last_s = stamp_s;
        ++sent;
        spdlog::info("rogue: sent {} of {} on {} for tick t = {:.3f} s (plant at t = {:.3f} s, {} readers matched): "
                     "{} sample, {}",
                     sent, count, topic, stamp_s, hil::dds::stamp_to_s(last_truth_stamp), rogue->matched(),
                     kind_name(kind), what);
      }
    }
    if (rogue && !rogue->flush(std::chrono::seconds(2)))
      spdlog::warn("rogue: not every reader acknowledged the bad samples within 2 s");
    if (sent < count) {
      spdlog::error("rogue: stopped after {} of {} bad samples on {} (plant at t = {:.3f} s)", sent, count, topic,
                    hil::dds::stamp_to_s(last_truth_stamp));
      return kExitNoPlant;
    }
    spdlog::info("rogue: done, {} bad samples on {} from t = {:.3f} s to {:.3f} s", sent, topic, first_s, last_s);
    if (json) {
      hil::Json j;  // the times to 6 decimals, as printf gave them
      j["topic"] = topic;
      j["kind"] = kind_arg;
      j["sent"] = sent;
      j["first_s"] = hil::json::rounded(first_s, 6);
      j["last_s"] = hil::json::rounded(last_s, 6);
      std::printf("%s\n", hil::json::dump(j).c_str());
    }
  } catch (const std::exception& e) {
    spdlog::error("rogue: {}", e.what());
    return kExitArguments;
  }
  return 0;
}
