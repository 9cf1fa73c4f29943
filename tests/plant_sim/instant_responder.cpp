// instant_responder: a test peer for plant_sim in lockstep. It learns the model from model/info, and answers
// every SensorFrame at a control tick (stamp a multiple of the control period) at once with forces for that
// tick: an ActuatorCommand on mpc/command (--answer command) or an ActuatorState on actuators/state
// (--answer state), stamp_ns = the frame's stamp, force_i = clamp(-gain * values[i mod n_sensors], +-limit).
// Deterministic: the same frames give the same answers. A repeated frame (same seq) is answered again (the
// plant keeps the first answer for a stamp). --bad-tick K --bad-kind nan|length|limit answers tick K with an
// invalid vector instead (the plant must reject it and keep its previous forces). Exits after --ticks
// answered ticks or --timeout-s.
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"

int main(int argc, char** argv) {
  using namespace std::chrono_literals;
  CLI::App app{"instant_responder: answers plant_sim's sensor frames in lockstep"};
  std::string answer = "command";
  double gain = 0.0, timeout_s = 60.0;
  long ticks = -1, bad_tick = -1;
  std::string bad_kind = "nan";
  app.add_option("--answer", answer, "command | state")->check(CLI::IsMember({"command", "state"}));
  app.add_option("--gain", gain, "force_i = -gain * values[i mod n_sensors] (N per sensor unit)");
  app.add_option("--ticks", ticks, "exit after answering this many distinct ticks (-1: until timeout)");
  app.add_option("--bad-tick", bad_tick, "send an invalid force vector (--bad-kind) at this tick instead");
  app.add_option("--bad-kind", bad_kind, "nan | length | limit")->check(CLI::IsMember({"nan", "length", "limit"}));
  app.add_option("--timeout-s", timeout_s, "give up after this long");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  hil::dds::Participant participant("instant_responder");
  hil::dds::Reader<hil::msg::ModelInfo> info_reader(participant, hil::dds::topics::kModelInfo);
  hil::dds::Reader<hil::msg::SensorFrame> frames(participant, hil::dds::topics::kSensors);
  hil::dds::Writer<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);
  hil::dds::Writer<hil::msg::ActuatorState> states(participant, hil::dds::topics::kActuatorState);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(timeout_s * 1e3));
  auto remaining = [&] { return std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - std::chrono::steady_clock::now()); };

  hil::msg::ModelInfo info;
  if (!info_reader.take(info, remaining())) { std::fprintf(stderr, "instant_responder: no model/info\n"); return 2; }
  const uint64_t period_ns = static_cast<uint64_t>(std::llround(info.control_period_s() * 1e9));
  const size_t m = info.n_actuators();
  std::fprintf(stderr, "instant_responder: model %s, %zu actuators, control period %llu ns\n",
               info.building_name().c_str(), m, static_cast<unsigned long long>(period_ns));
  std::set<uint64_t> answered;
  uint64_t seq = 0;
  hil::msg::SensorFrame f;
  while (remaining().count() > 0 && (ticks < 0 || static_cast<long>(answered.size()) < ticks)) {
    if (!frames.take(f, std::min<std::chrono::nanoseconds>(remaining(), 100ms))) continue;
    if (period_ns == 0 || f.stamp_ns() % period_ns != 0) continue;
    const long tick = static_cast<long>(f.stamp_ns() / period_ns);
    std::vector<std::vector<double>> to_send;
    std::vector<double> force(m, 0.0);
    for (size_t i = 0; i < m; ++i) {
      const double v = f.values().empty() ? 0.0 : f.values()[i % f.values().size()];
      const double limit = i < info.force_max_N().size() ? info.force_max_N()[i] : 0.0;
      force[i] = std::isfinite(v) ? std::clamp(-gain * v, -limit, limit) : 0.0;
    }
    if (tick == bad_tick) {
      auto bad = force;
      if (bad_kind == "nan") bad[0] = std::numeric_limits<double>::quiet_NaN();
      else if (bad_kind == "length") bad.pop_back();
      else bad[0] = 2.0 * (info.force_max_N().empty() ? 1.0 : info.force_max_N()[0]) + 1.0;
      to_send = {bad};
    } else {
      to_send = {force};
    }
    for (const auto& u : to_send) {
      if (answer == "command") {
        hil::msg::ActuatorCommand c;
        c.stamp_ns(f.stamp_ns()); c.seq(seq++); c.force_N(u); c.valid_until_ns(f.stamp_ns() + 2 * period_ns);
        commands.write(c);
      } else {
        hil::msg::ActuatorState s;
        s.stamp_ns(f.stamp_ns()); s.seq(seq++); s.force_N(u);
        s.stroke_m(std::vector<double>(u.size(), 0.0)); s.status(std::vector<uint8_t>(u.size(), 0));
        states.write(s);
      }
    }
    answered.insert(f.stamp_ns());
  }
  commands.wait_for_acknowledgments(2s);
  states.wait_for_acknowledgments(2s);
  std::printf("%s\n", hil::json::dump(hil::Json{{"answered_ticks", answered.size()}}).c_str());
  return ticks < 0 || static_cast<long>(answered.size()) >= ticks ? 0 : 1;
}
