#pragma once
// Command-line parsing with the registry's exit codes: --help and --version exit 0, a bad command line exits
// hil::exit_code::kUsage (2) with CLI11's message on stderr, in every executable.
//   if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
#include <CLI/CLI.hpp>

#include <optional>

#include "idl/registry.hpp"

namespace hil {

inline std::optional<int> parse_cli(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints help, version or the error
    return rc == 0 ? exit_code::kOk : exit_code::kUsage;
  }
  return std::nullopt;
}

}  // namespace hil
