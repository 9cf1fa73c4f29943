// hil-registry: the registry of health codes, exit codes and fault kinds (idl/registry.hpp) as JSON or Markdown.
//
//   hil-registry --json [--out FILE]       what the launcher and the report read (build/share/hil/registry.json)
//   hil-registry --markdown [--out FILE]   docs/registry.md
#include <CLI/CLI.hpp>

#include <fstream>
#include <iostream>

#include "idl/cli_parse.hpp"
#include "idl/registry_text.hpp"

int main(int argc, char** argv) {
  CLI::App app{"hil-registry: the health codes, exit codes and fault kinds of the testbench"};
  bool json = false;
  bool markdown = false;
  std::string out;
  app.add_flag("--json", json, "write the registry as JSON");
  app.add_flag("--markdown", markdown, "write the registry as Markdown (docs/registry.md)");
  app.add_option("--out", out, "the file to write (default: standard output)");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  if (json == markdown) {
    std::cerr << "hil-registry: give exactly one of --json and --markdown\n";
    return hil::exit_code::kUsage;
  }
  const std::string text = json ? hil::registry::to_json() : hil::registry::to_markdown();
  if (out.empty()) {
    std::cout << text;
    return hil::exit_code::kOk;
  }
  std::ofstream f(out);
  f << text;
  if (!f.flush()) {
    std::cerr << "hil-registry: cannot write " << out << "\n";
    return hil::exit_code::kFailure;
  }
  return hil::exit_code::kOk;
}
