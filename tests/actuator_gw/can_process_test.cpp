// What actuator_gw's and cylinder_sim's mains share (actuator_gw/can_process.hpp): --building with its old
// name --config, and the CAN configuration's load, whose errors are hil::InputError (exit 2); and the ideal
// cylinders of actuator_gw --cylinders ideal (actuator_gw/ideal_cylinders.hpp); what a fault command asks of
// cylinder_sim (actuator_gw/cylinder_faults.hpp); actuator_gw's end-of-run counters and RPDO log
// (actuator_gw/gateway_report.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <limits>
#include <string>
#include <vector>

#include "actuator_gw/can_process.hpp"
#include "actuator_gw/cylinder_faults.hpp"
#include "actuator_gw/gateway_report.hpp"
#include "idl/loop_timing.hpp"
#include "actuator_gw/ideal_cylinders.hpp"
#include "idl/registry.hpp"
#include "tests/support/child_process.hpp"

namespace {

std::string two_cylinders() { return hil::test::source_dir() + "/tests/actuator_gw/two_cylinders.toml"; }

int parse(CLI::App& app, std::vector<std::string> args) {
  std::reverse(args.begin(), args.end());  // CLI11 takes the arguments in reverse order
  try {
    app.parse(args);
    return 0;
  } catch (const CLI::ParseError& e) {
    return e.get_exit_code() != 0 ? 2 : 0;
  }
}

TEST(CanProcess, BuildingIsTheOptionAndConfigItsOldName) {
  for (const std::string flag : {"--building", "--config"}) {
    CLI::App app;
    std::string path;
    hil::can::add_building_option(app, path);
    EXPECT_EQ(parse(app, {flag, "some/file.toml"}), 0) << flag;
    EXPECT_EQ(path, "some/file.toml") << flag;
  }
  CLI::App app;
  std::string path;
  hil::can::add_building_option(app, path);
  EXPECT_EQ(parse(app, {}), 2) << "the file is required";
}

TEST(CanProcess, ABadConfigurationIsAnInputErrorNamingTheFile) {
  EXPECT_EQ(hil::can::load_can_config(two_cylinders()).cylinders.size(), 3u);
  try {
    const std::string missing = std::string("missing-cylinders") + ".toml";  // not a file of the repository
    hil::can::load_can_config(hil::test::source_dir() + "/tests/actuator_gw/" + missing);
    FAIL() << "no exception";
  } catch (const hil::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing-cylinders.toml"), std::string::npos) << e.what();
  }
}

hil::can::CommandSample command(uint64_t seq, std::vector<double> f) {
  hil::can::CommandSample c;
  c.stamp_ns = seq * 10'000'000;
  c.seq = seq;
  c.force_N = std::move(f);
  c.valid_until_ns = c.stamp_ns + 20'000'000;
  return c;
}

TEST(IdealCylinders, ValidCommandsAreTheClampedStateAndBadOnesAreRejected) {
  hil::can::IdealCylinders ideal(hil::can::load_can_config(two_cylinders()));  // limits 1e5, 1e5, 5e4 N
  ASSERT_EQ(ideal.size(), 3u);
  std::string why;
  const auto s = ideal.apply(command(4, {1.0e3, -2.0e5, 6.0e4}), &why);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->stamp_ns, 40'000'000u);
  EXPECT_EQ(s->seq, 4u);
  EXPECT_EQ(s->force_N, (std::vector<double>{1.0e3, -1.0e5, 5.0e4}));
  EXPECT_EQ(s->stroke_m, (std::vector<double>{0.0, 0.0, 0.0}));
  EXPECT_EQ(s->status, std::vector<uint8_t>(3, static_cast<uint8_t>(hil::can::DeviceState::kActive)));

  EXPECT_FALSE(ideal.apply(command(5, {1.0, 2.0}), &why));
  EXPECT_EQ(why, "mpc/command seq 5 rejected (length or non-finite force)");
  EXPECT_FALSE(ideal.apply(command(6, {1.0, std::numeric_limits<double>::quiet_NaN(), 3.0}), &why));
  EXPECT_NE(why.find("seq 6"), std::string::npos);
  EXPECT_FALSE(ideal.apply(command(7, {1.0, 2.0, std::numeric_limits<double>::infinity()})));

  // The next valid command replaces every force.
  const auto t = ideal.apply(command(8, {-5.0, 6.0, -7.0}));
  ASSERT_TRUE(t);
  EXPECT_EQ(t->force_N, (std::vector<double>{-5.0, 6.0, -7.0}));
}

TEST(CylinderFaults, TargetsKindsAndRejections) {
  using hil::can::CylinderFault;
  using Verdict = hil::can::CylinderFaultRequest::Verdict;
  const std::vector<std::string> names = {"A01", "A02", "A03"};
  auto r = hil::can::resolve_cylinder_fault("cylinder_sim", "stuck", names);
  EXPECT_EQ(r.verdict, Verdict::kApply);
  EXPECT_EQ(r.cylinders, (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_FALSE(r.clear);
  EXPECT_EQ(r.fault, CylinderFault::kStuck);

  for (const std::string target : {"A02", "cylinder_sim/A02"}) {
    r = hil::can::resolve_cylinder_fault(target, "pressure_loss", names);
    EXPECT_EQ(r.verdict, Verdict::kApply) << target;
    EXPECT_EQ(r.cylinders, (std::vector<std::size_t>{1})) << target;
    EXPECT_EQ(r.fault, CylinderFault::kPressureLoss) << target;
  }
  r = hil::can::resolve_cylinder_fault("A03", "clear", names);
  EXPECT_EQ(r.verdict, Verdict::kApply);
  EXPECT_TRUE(r.clear);
  EXPECT_EQ(r.cylinders, (std::vector<std::size_t>{2}));
  EXPECT_EQ(hil::can::resolve_cylinder_fault("cylinder_sim/A01", "silent", names).fault, CylinderFault::kSilent);

  // Another process's fault: nothing to say.
  for (const std::string target : {"plant_sim", "estimator", "A04", "sensor/3"})
    EXPECT_EQ(hil::can::resolve_cylinder_fault(target, "stuck", names).verdict, Verdict::kNotOurs) << target;
  // Ours but wrong: rejected with the text of the event.
  r = hil::can::resolve_cylinder_fault("cylinder_sim/A04", "stuck", names);
  EXPECT_EQ(r.verdict, Verdict::kRejected);
  EXPECT_EQ(r.rejection, "fault command for unknown cylinder 'cylinder_sim/A04' ignored");
  EXPECT_EQ(hil::can::resolve_cylinder_fault("cylinder_sim", "stuck", {}).verdict, Verdict::kRejected);
  r = hil::can::resolve_cylinder_fault("A01", "jammed", names);
  EXPECT_EQ(r.verdict, Verdict::kRejected);
  EXPECT_EQ(r.rejection, "fault kind 'jammed' unknown (stuck, pressure_loss, silent, clear); ignored");
  EXPECT_TRUE(r.cylinders.empty());
}

TEST(LoopTiming, TheFirstStallsOverFiveMsKeptWithTheirWallClock) {
  hil::LoopTiming t;
  t.wake_late.note_ns(5'000'000, 1'000'000'000);  // exactly 5 ms: not above
  t.wake_late.note_ns(4'000'000, 1'000'000'000);
  EXPECT_EQ(t.wake_late.over_5ms, 0u);
  EXPECT_TRUE(t.wake_late.events.empty());
  for (int k = 0; k < 40; ++k) t.wake_late.note_ns(6'000'000 + k, 2'000'000'000 + k * 10'000'000LL);
  EXPECT_EQ(t.wake_late.over_5ms, 40u) << "every one counted";
  ASSERT_EQ(t.wake_late.events.size(), hil::LoopTiming::kMaxEvents) << "the first 32 kept";
  EXPECT_EQ(t.wake_late.events.front(), (std::pair<int64_t, int64_t>{2'000'000'000, 6'000'000}));
  t.work.note_ns(49'947'900, 1'798'204'466'546'000'000);
  hil::Json j;
  t.add_to(j);
  EXPECT_EQ(j["work_events"].dump(), "[[1798204466.546,49.9]]");
  EXPECT_EQ(j["wake_late_events"].size(), 32u);
  EXPECT_EQ(j["wake_late_events"][1].dump(), "[2.01,6.0]");
}

TEST(GatewayReport, CountersAsOneJsonObjectAndTheRpdoLog) {
  hil::can::GatewayCounters c;
  c.commands = 3;
  c.frames_sent = 90;
  c.syncs = 3;
  c.planned_input_periods = 2;
  c.bus_load_percent = 12.34567;
  c.ticks = 7;
  c.tick_late_mean_us = 1.26;
  c.tick_late_max_us = 9.96;
  c.period_ns = 10'000'000;
  c.tick_grid_realtime_ns = 1'797'000'000'000'000'000;
  c.sync_phase_moves = 4;
  c.sync_phase_moved_us = 2000.04;
  c.sync_lead_median_us = 1012.36;
  c.command_clock_delta_min_ns = -2'345'678;  // the guest's clock 2.3 ms behind, say
  c.timing.wake_late.note_ns(16'332'440, 1'798'204'464'780'400'000);  // with the wall clock: an event
  c.timing.wake_late.note_ns(6'000'000);                              // without: counted, not listed
  c.timing.wake_late.note_ns(-1'000);  // early: not late
  c.timing.work.note_ns(812'060);
  c.tx = {{"vcan0", 60, 1, 2, 3, 128, 10}, {"vcan1", 30, 0, 0, 0, 64, 64}};
  // One compact line (hil::Json, idl/json.hpp), the keys in this order; the rounded values parse back as the
  // text "%.3f" / "%.1f" printed before.
  EXPECT_EQ(hil::can::to_json(c),
            "{\"commands\":3,\"frames_sent\":90,\"frames_dropped\":0,\"frames_received\":0,"
            "\"frames_rejected\":0,\"commands_dropped_at_recovery\":0,\"syncs\":3,\"planned_input_periods\":2,\"states\":0,"
            "\"health_events\":0,\"bus_load_percent\":12.346,\"ticks\":7,\"periods_missed\":0,"
            "\"tick_late_mean_us\":1.3,\"tick_late_max_us\":10.0,\"period_ns\":10000000,"
            "\"tick_grid_realtime_ns\":1797000000000000000,\"sync_phase_moves\":4,\"sync_phase_moved_us\":2000.0,"
            "\"sync_lead_median_us\":1012.4,\"command_clock_delta_min_ns\":-2345678,\"wake_late_max_us\":16332.4,"
            "\"wake_late_over_5ms\":2,\"work_max_us\":812.1,\"work_over_5ms\":0,"
            "\"wake_late_events\":[[1798204464.78,16.3]],\"work_events\":[],\"tx\":[{\"interface\":\"vcan0\",\"sent\":60,"
            "\"dropped_enobufs\":1,\"dropped_eagain\":2,\"dropped_other\":3,\"txqueuelen\":128,"
            "\"txqueuelen_at_open\":10},{\"interface\":\"vcan1\",\"sent\":30,\"dropped_enobufs\":0,"
            "\"dropped_eagain\":0,\"dropped_other\":0,\"txqueuelen\":64,\"txqueuelen_at_open\":64}]}");
  c.tx.clear();
  EXPECT_NE(hil::can::to_json(c).find("\"tx\":[]"), std::string::npos) << "no interface: an empty list";
  c.command_clock_delta_min_ns.reset();
  EXPECT_NE(hil::can::to_json(c).find("\"command_clock_delta_min_ns\":null"), std::string::npos)
      << "no command taken: null, not 0 (0 would be a clock offset)";

  const std::string path = ::testing::TempDir() + "can_process_test_rpdo.csv";
  std::string error;
  ASSERT_TRUE(hil::can::write_rpdo_log(path, {{10'000'000, 1, 1'797'000'000'000'000'123, 1'797'000'000'000'000'001, 1'797'000'000'000'000'050,
                                                     1'797'000'000'000'000'100},
                                                    {20'000'000, 2, -1}},
                                             &error))
      << error;
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,taken_realtime_ns\n"
                        "10000000,1,1797000000000000123,1797000000000000001,1797000000000000050,1797000000000000100\n"
                        "20000000,2,-1,0,0,0\n");
  std::remove(path.c_str());
  const std::string missing_dir = std::string("missing-dir") + "/";  // a directory that does not exist
  EXPECT_FALSE(hil::can::write_rpdo_log(::testing::TempDir() + missing_dir + "rpdo.csv", {}, &error));
  EXPECT_FALSE(error.empty());
}

}  // namespace
