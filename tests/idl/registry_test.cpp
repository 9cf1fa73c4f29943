// The registry (idl/registry.hpp): its tables are consistent, its JSON is what the launcher reads, and
// docs/registry.md is its current Markdown; the command-line parse exits with the registry's codes.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "idl/cli_parse.hpp"
#include "idl/registry.hpp"
#include "idl/registry_text.hpp"

namespace {

using namespace hil::registry;

// The number block of each source (idl/registry.hpp, "Numbering").
bool in_block(const HealthCodeInfo& h) {
  if (h.source == "actuator_gw" || h.source == "cylinder_sim") return h.code >= 800 && h.code < 900;
  if (h.source == "plant_sim") return h.code >= 5000 && h.code < 6000;
  if (h.source == "estimator") return h.code >= 6000 && h.code < 7000;
  if (h.source == "mpc") return h.code >= 7000 && h.code < 8000;
  if (h.source == "dds") return h.code >= 9000 && h.code < 10000;
  return false;
}

TEST(Registry, HealthCodesAreUniqueNamedAfterTheirSourceAndInItsBlock) {
  std::set<uint32_t> codes;
  std::set<std::string_view> names;
  for (const auto& h : health_codes()) {
    EXPECT_TRUE(codes.insert(h.code).second) << "code " << h.code << " twice";
    EXPECT_TRUE(names.insert(h.name).second) << "name " << h.name << " twice";
    EXPECT_EQ(h.name.substr(0, h.source.size() + 1), std::string(h.source) + ".") << h.name;
    EXPECT_TRUE(in_block(h)) << h.code << " (" << h.name << ") outside the block of " << h.source;
    EXPECT_FALSE(h.meaning.empty()) << h.name;
    for (char ch : h.name.substr(h.source.size() + 1))
      EXPECT_TRUE(std::islower(static_cast<unsigned char>(ch)) || ch == '_') << h.name << ": not snake_case";
  }
}

TEST(Registry, LookupByCodeAndName) {
  const HealthCodeInfo* by_code = find_health_code(hil::codes::actuator_gw::kLinkDown);
  ASSERT_NE(by_code, nullptr);
  EXPECT_EQ(by_code->name, "actuator_gw.link_down");
  EXPECT_EQ(find_health_code("actuator_gw.link_down"), by_code);
  EXPECT_EQ(find_health_code("actuator_gw.link_dwn"), nullptr);
  EXPECT_EQ(find_health_code(uint32_t{4242}), nullptr);
}

TEST(Registry, ExitCodesAndFaultKindsAreUnique) {
  std::set<int> exits;
  for (const auto& e : exit_codes()) EXPECT_TRUE(exits.insert(e.code).second) << e.code;
  EXPECT_EQ(exits, (std::set<int>{0, 1, 2, 3, 4, 5}));
  std::set<std::string_view> kinds;
  for (const auto& f : fault_kinds()) {
    EXPECT_TRUE(kinds.insert(f.kind).second) << f.kind;
    EXPECT_FALSE(f.target.empty()) << f.kind;
  }
}

TEST(Registry, JsonCarriesEveryRowWithTheLaunchersSchema) {
  const auto j = nlohmann::json::parse(to_json());
  ASSERT_EQ(j.at("health_codes").size(), health_codes().size());
  ASSERT_EQ(j.at("exit_codes").size(), exit_codes().size());
  ASSERT_EQ(j.at("fault_kinds").size(), fault_kinds().size());
  const auto& first = j["health_codes"][0];
  EXPECT_EQ(first.at("code").get<uint32_t>(), health_codes()[0].code);
  EXPECT_EQ(first.at("name").get<std::string>(), health_codes()[0].name);
  for (const auto& f : j["fault_kinds"]) {
    if (f.at("kind") == "can_flood") {
      EXPECT_EQ(f.at("params"), nlohmann::json::array({"gap_ms", "seed"}));
      EXPECT_EQ(f.at("performer"), "launcher");
      EXPECT_EQ(f.at("target"), "can_interface");
    }
    if (f.at("kind") == "sensor_dropout") {
      EXPECT_EQ(f.at("params"), nlohmann::json::array({"probability"}));
    }
    if (f.at("kind") == "kill") {
      EXPECT_TRUE(f.at("params").empty());
    }
  }
}

TEST(Registry, DocsPageIsTheCurrentMarkdown) {
  const char* root = std::getenv("HIL_SOURCE_DIR");
  ASSERT_NE(root, nullptr) << "ctest sets HIL_SOURCE_DIR";
  std::ifstream f(std::string(root) + "/docs/registry.md");
  ASSERT_TRUE(f) << "docs/registry.md missing: build/bin/hil-registry --markdown --out docs/registry.md";
  std::stringstream page;
  page << f.rdbuf();
  EXPECT_EQ(page.str(), to_markdown())
      << "docs/registry.md is stale: run build/bin/hil-registry --markdown --out docs/registry.md";
}

std::string last_stdout;

int parse(std::vector<std::string> args, bool* flag = nullptr) {
  CLI::App app{"test"};
  bool f = false;
  app.add_flag("--flag", f);
  std::vector<char*> argv;
  static std::string name = "prog";
  argv.push_back(name.data());
  for (auto& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  auto rc = hil::parse_cli(app, static_cast<int>(argv.size()), argv.data());
  last_stdout = testing::internal::GetCapturedStdout();
  testing::internal::GetCapturedStderr();
  if (flag) *flag = f;
  return rc.value_or(-1);
}

TEST(ParseCli, BadFlagExitsUsageHelpExitsOkGoodLineGoesOn) {
  EXPECT_EQ(parse({"--no-such-flag"}), hil::exit_code::kUsage);
  EXPECT_EQ(parse({"--help"}), hil::exit_code::kOk);
  bool flag = false;
  EXPECT_EQ(parse({"--flag"}, &flag), -1);
  EXPECT_TRUE(flag);
}

TEST(ParseCli, VersionNamesTheProgramTheVersionAndTheCommit) {
  EXPECT_EQ(parse({"--version"}), hil::exit_code::kOk);
  EXPECT_EQ(last_stdout.rfind("prog " + std::string(hil::project_version()) + " (commit ", 0), 0u) << last_stdout;
  EXPECT_NE(std::string(hil::project_commit()), "");
  EXPECT_NE(std::string(hil::project_version()).find('.'), std::string::npos);
}

}  // namespace
