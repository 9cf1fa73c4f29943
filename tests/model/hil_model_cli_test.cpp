// The hil-model executable: `info --json` on the paper tower (the "done when"), errors, export.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <regex>

#include "idl/registry.hpp"
#include "model/building.hpp"
#include "model/mat_io.hpp"
#include "tests/model/test_paths.hpp"
#include "tests/support/child_process.hpp"

namespace {

using hil::test::ChildProcess;
constexpr std::chrono::seconds kTimeout{60};

struct RunResult {
  int code;
  std::string output;
};

RunResult run(std::vector<std::string> args) {
  args.insert(args.begin(), hil::test::bin_dir() + "/hil-model");
  ChildProcess p(args);
  const int code = p.wait(kTimeout);
  return {code, p.output()};
}

std::string last_line(const std::string& s) {
  std::string t = s;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const auto nl = t.find_last_of('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

double number(const std::string& json, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\":(-?[0-9.eE+-]+)");
  if (!std::regex_search(json, m, re)) ADD_FAILURE() << "no key " << key << " in " << json;
  return m.empty() ? -1.0 : std::stod(m[1].str());
}

TEST(HilModelCli, InfoJsonOnThePaperTower) {
  const RunResult r = run({"info", hil::test::paper_building(), "--json"});
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string json = last_line(r.output);
  ASSERT_EQ(json.front(), '{') << json;
  ASSERT_EQ(json.back(), '}') << json;
  EXPECT_EQ(number(json, "n_dof"), 152);
  EXPECT_EQ(number(json, "n_state"), 304);
  EXPECT_EQ(number(json, "n_actuators"), 28);
  EXPECT_EQ(number(json, "n_sensors"), 72);
  EXPECT_NEAR(number(json, "initial_energy_J"), 13906.0, 13.906);
  EXPECT_GT(number(json, "mass_kg"), 0.0);
  EXPECT_GT(number(json, "reduced_order"), 0);
  EXPECT_LT(number(json, "reduced_order"), 304);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(json, m, std::regex("\"eigenfrequencies_hz\":\\[([^\\]]*)\\]")));
  const std::string list = m[1].str();
  EXPECT_EQ(std::count(list.begin(), list.end(), ','), 9) << list;
  EXPECT_NE(r.output.find("DOFs"), std::string::npos);
}

TEST(HilModelCli, ReductionOverride) {
  const RunResult r = run({"info", hil::test::paper_building(), "--json", "--modes", "5", "--max-frequency-hz", "0"});
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string json = last_line(r.output);
  EXPECT_EQ(number(json, "reduced_n_modes"), 5);
}

TEST(HilModelCli, BadFileNamesKeyAndLine) {
  const std::string path = "/tmp/hil_model_cli_test_" + std::to_string(::getpid()) + ".toml";
  {
    std::ofstream f(path);
    f << "building = { name = \"x\" }\n"
         "material = [ { name = \"steel\", E_Pa = -1.0, poisson = 0.3, density_kg_m3 = 7850.0 } ]\n";
  }
  const RunResult r = run({"info", path});
  std::remove(path.c_str());
  EXPECT_EQ(r.code, hil::exit_code::kUsage);  // idl/registry.hpp
  EXPECT_NE(r.output.find(path + ":2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("material[0].E_Pa"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("must be positive"), std::string::npos) << r.output;
}

TEST(HilModelCli, ExportWritesTheModel) {
  const std::string path = "/tmp/hil_model_cli_test_" + std::to_string(::getpid()) + ".mat";
  const RunResult r = run({"export", hil::test::paper_building(), path});
  ASSERT_EQ(r.code, 0) << r.output;
  const hil::model::PhModel m = hil::model::load_mat_model(path);
  const hil::model::PhModel ref = hil::model::load_model(hil::test::paper_building());
  EXPECT_TRUE(m.K == ref.K);
  EXPECT_TRUE(m.C == ref.C);
  // And info reads MAT models too.
  const RunResult info = run({"info", path, "--json"});
  std::remove(path.c_str());
  ASSERT_EQ(info.code, 0) << info.output;
  EXPECT_EQ(number(last_line(info.output), "n_dof"), 152);
}

TEST(HilModelCli, BuildingAsOptionLikeEveryProcess) {
  // --building FILE is the positional BUILDING under the name the processes use; export's OUT stays positional.
  const RunResult r = run({"info", "--building", hil::test::paper_building(), "--json"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(number(last_line(r.output), "n_dof"), 152);
  const std::string path = "/tmp/hil_model_cli_option_" + std::to_string(::getpid()) + ".mat";
  const RunResult e = run({"export", "--building", hil::test::paper_building(), path});
  ASSERT_EQ(e.code, 0) << e.output;
  EXPECT_EQ(hil::model::load_mat_model(path).n_dof(), 152);
  std::remove(path.c_str());
  EXPECT_EQ(run({"info"}).code, hil::exit_code::kUsage);  // neither given
}

TEST(HilModelCli, TowerWritesABuildingThatLoads) {
  // `tower` writes the generator's file (model/tower.hpp) to -o or stdout; bad options exit 2 with the reason.
  const std::string path = "/tmp/hil_model_cli_tower_" + std::to_string(::getpid()) + ".toml";
  const RunResult r = run({"tower", "--storeys", "4", "--bays-x", "2", "--layout", "diagonals", "-o", path});
  ASSERT_EQ(r.code, 0) << r.output;
  const hil::model::PhModel m = hil::model::load_model(path);
  std::remove(path.c_str());
  EXPECT_EQ(m.n_dof(), 6 * 2 + 6 * 6 * 4);
  EXPECT_EQ(m.n_inputs(), 6 * 2 * 2);  // 6 facade bays, 2 modules (3 + 1 storeys), an X each
  const RunResult out = run({"tower", "--storeys", "1"});
  ASSERT_EQ(out.code, 0) << out.output;
  EXPECT_EQ(out.output.rfind("# A 1-storey tower", 0), 0u) << out.output.substr(0, 80);
  const RunResult bad = run({"tower", "--storeys", "0"});
  EXPECT_EQ(bad.code, hil::exit_code::kUsage);
  EXPECT_NE(bad.output.find("storeys must be at least 1 (got 0)"), std::string::npos) << bad.output;
  const RunResult layout = run({"tower", "--storeys", "3", "--layout", "columns"});
  EXPECT_EQ(layout.code, hil::exit_code::kUsage);
  EXPECT_NE(layout.output.find("unknown actuator layout 'columns'"), std::string::npos) << layout.output;
}

}  // namespace
