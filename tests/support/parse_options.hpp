#pragma once
// The options tests' parser: a process's add_*_options on a fresh CLI::App, then the arguments (without the
// program name); throws CLI::ParseError as CLI11 does.
#include <algorithm>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace hil::test {
template <class Options, class AddOptions>
Options parse_options(AddOptions add_options, std::vector<std::string> args) {
  CLI::App app{"test"};
  Options o;
  add_options(app, o);
  std::reverse(args.begin(), args.end());  // CLI11's vector form takes the arguments in reverse order
  app.parse(args);
  return o;
}
}  // namespace hil::test
