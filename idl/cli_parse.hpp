#pragma once
// Command-line parsing with the registry's exit codes: --help and --version exit 0, a bad command line exits
// hil::exit_code::kUsage (2) with CLI11's message on stderr, in every executable. --version prints
// "<program> <version> (commit <commit>)" (idl/version.hpp).
//   if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
#include <CLI/CLI.hpp>

#include <optional>
#include <string>

#include "idl/registry.hpp"
#include "idl/version.hpp"

namespace hil {

inline std::optional<int> parse_cli(CLI::App& app, int argc, char** argv) {
  if (!app.get_version_ptr()) {
    std::string program = argc > 0 ? std::string(argv[0]) : app.get_name();
    program = program.substr(program.find_last_of('/') + 1);
    app.set_version_flag("--version", version_line(program), "print the version and the commit, then exit");
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints help, version or the error
    return rc == 0 ? exit_code::kOk : exit_code::kUsage;
  }
  return std::nullopt;
}

}  // namespace hil
