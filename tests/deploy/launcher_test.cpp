// hil-launch end to end with real processes: the closed loop scenario passes its assertions and writes
// its report; an impossible bound makes it fail; a bad scenario file is a clear error naming the key.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::string launcher() { return hil::test::bin_dir() + "/hil-launch"; }
std::string scenario(const std::string& name) { return hil::test::source_dir() + "/deploy/scenarios/" + name; }
std::string read(const fs::path& p) { std::ifstream f(p); std::stringstream s; s << f.rdbuf(); return s.str(); }

TEST(Launcher, ClosedLoopScenarioPassesAndReports) {
  const fs::path out = fs::temp_directory_path() / ("hil_launch_ok_" + std::to_string(::getpid()));
  fs::remove_all(out);
  fs::create_directories(out / "logs");  // an earlier run into the same directory: its logs must not stay
  std::ofstream(out / "logs/plant_sim.log") << "--- start: an earlier run\n";
  std::ofstream(out / "logs/rogue.log") << "--- start: an earlier run\n";
  hil::test::ChildProcess run({launcher(), scenario("ideal-truth.toml"), "--out", out.string(), "--set", "duration_s=0.3"});
  ASSERT_EQ(run.wait(300s), 0) << run.output();
  const std::string output = run.output();
  // The report's path is the last line.
  std::string last = output.substr(output.find_last_of('\n', output.size() - 2) + 1);
  EXPECT_EQ(last, (out / "report.md").string() + "\n");
  const std::string report = read(out / "report.md");
  EXPECT_NE(report.find("Result: **PASS**"), std::string::npos) << report;
  EXPECT_TRUE(fs::exists(out / "record.h5"));
  EXPECT_TRUE(fs::exists(out / "report.html"));
  EXPECT_TRUE(fs::exists(out / "plots/energy.png"));
  const std::string plant_log = read(out / "logs/plant_sim.log");
  EXPECT_EQ(plant_log.find("an earlier run"), std::string::npos) << plant_log;
  EXPECT_NE(plant_log.find("--- start: "), std::string::npos) << plant_log;
  EXPECT_FALSE(fs::exists(out / "logs/rogue.log"));
  fs::remove_all(out);
}

TEST(Launcher, SecureScenarioRunsWithEveryParticipantAuthenticated) {
  const fs::path out = fs::temp_directory_path() / ("hil_launch_sec_" + std::to_string(::getpid()));
  fs::remove_all(out);
  hil::test::ChildProcess run({launcher(), scenario("ideal-estimator-secure.toml"), "--out", out.string(), "--set",
                               "duration_s=0.2"});
  ASSERT_EQ(run.wait(300s), 0) << run.output();
  EXPECT_TRUE(fs::exists(out / "pki/mpc.permissions.p7s"));
  EXPECT_NE(read(out / "report.md").find("Result: **PASS**"), std::string::npos);
  fs::remove_all(out);
}

TEST(Launcher, ImpossibleBoundFails) {
  const fs::path dir = fs::temp_directory_path() / ("hil_launch_bad_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string text = read(scenario("ideal-truth.toml"));
  text += "\n[[assert]]\nname = \"impossible\"\nkind = \"withdrawn_at_least_J\"\nvalue = 1e9\n";
  std::ofstream(dir / "impossible.toml") << text;
  hil::test::ChildProcess run({launcher(), (dir / "impossible.toml").string(), "--out", (dir / "out").string(),
                               "--set", "duration_s=0.1"});
  EXPECT_EQ(run.wait(300s), 1) << run.output();
  const std::string report = read(dir / "out/report.md");
  EXPECT_NE(report.find("| impossible | **FAIL** |"), std::string::npos) << report;
  fs::remove_all(dir);
}

TEST(Launcher, BadScenarioNamesTheKey) {
  const fs::path dir = fs::temp_directory_path() / ("hil_launch_key_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "bad.toml") << "[scenario]\nname = \"x\"\ntimeout_s = \"long\"\n[[process]]\nname=\"a\"\nexe=\"/bin/true\"\nrole=\"clock\"\n";
  hil::test::ChildProcess run({launcher(), (dir / "bad.toml").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(run.wait(60s), 2);
  EXPECT_NE(run.output().find("[scenario].timeout_s: expected float"), std::string::npos) << run.output();
  fs::remove_all(dir);
}

// A scenario that needs a CAN interface this host does not have runs inside deploy/vcan-run, whose /tmp is
// the guest's own: an output directory there is refused before anything starts, naming the reason; and
// an interface that is missing even inside vcan-run is an error, not a loop.
TEST(Launcher, CanScenarioWithoutVcanRefusesAnOutputUnderTmp) {
  const fs::path dir = fs::temp_directory_path() / ("hil_launch_can_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "can.toml") << "[scenario]\nname = \"x\"\ncan_interfaces = [\"hilnocan7\"]\n"
                                     "[[process]]\nname=\"a\"\nexe=\"/bin/true\"\nrole=\"clock\"\n";
  hil::test::ChildProcess run({launcher(), (dir / "can.toml").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(run.wait(60s), 2) << run.output();
  EXPECT_NE(run.output().find("runs inside deploy/vcan-run (no hilnocan7 here)"), std::string::npos) << run.output();
  EXPECT_FALSE(fs::exists(dir / "out"));
  hil::test::ChildProcess inner({launcher(), (dir / "can.toml").string(), "--out", (dir / "out").string()},
                                {{"HIL_LAUNCH_IN_VCAN_RUN", "1"}});
  EXPECT_EQ(inner.wait(60s), 2) << inner.output();
  EXPECT_NE(inner.output().find("hilnocan7 missing inside deploy/vcan-run"), std::string::npos) << inner.output();
  fs::remove_all(dir);
}

// The launcher's own faults (can_down, can_error_frames, can_flood, command_loss) check their parameters before
// anything starts: each wrong one is named with the file, the fault and what is expected (exit 2).
TEST(Launcher, BadFaultParameterIsNamed) {
  const fs::path dir = fs::temp_directory_path() / ("hil_launch_fault_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string head = "[scenario]\nname = \"x\"\ncan_interfaces = [\"vcan0\"]\n"
                           "[[process]]\nname=\"a\"\nexe=\"/bin/true\"\nrole=\"clock\"\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[[fault]]\nname=\"f\"\nat_s=0.1\nkind=\"can_flood\"\ntarget=\"vcan0\"\n",
       "fault[0] (f).duration_s: can_flood needs duration_s > 0"},
      {"[[fault]]\nname=\"f\"\nat_s=0.1\nkind=\"can_down\"\ntarget=\"vcan7\"\nduration_s=0.1\n",
       "fault[0] (f).target: 'vcan7' is not one of the scenario's can_interfaces (vcan0)"},
      {"[[fault]]\nname=\"f\"\nat_s=0.1\nkind=\"can_error_frames\"\ntarget=\"vcan0\"\nparameters=[0.5]\n",
       "fault[0] (f).parameters[0]: error_class must be an integer in 1..0x1FFFFFFF"},
      {"[[fault]]\nname=\"f\"\nat_s=0.1\nkind=\"command_loss\"\ntarget=\"a\"\n",
       "fault[0] (f).target: command_loss drops the packets of 'a' in its own network namespace"},
      {"[[fault]]\nname=\"f\"\nat_s=0.1\nkind=\"can_down\"\ntarget=\"vcan0\"\nduration=0.1\n",
       "fault[0] unknown key 'duration' (did you mean duration_s?); allowed: name, at_s, kind, target, duration_s"},
  };
  for (const auto& [fault, message] : cases) {
    std::ofstream(dir / "bad.toml") << head << fault;
    hil::test::ChildProcess run({launcher(), (dir / "bad.toml").string(), "--out", (dir / "out").string()});
    EXPECT_EQ(run.wait(60s), 2) << run.output();
    EXPECT_NE(run.output().find(message), std::string::npos) << "expected: " << message << "\n" << run.output();
    EXPECT_FALSE(fs::exists(dir / "out"));
  }
  fs::remove_all(dir);
}

}  // namespace
