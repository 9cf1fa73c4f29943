#pragma once
// Test support for multi-process tests: the project's child process (idl/child_process.hpp, shared with
// bench_gateway) and where ctest puts the executables and the sources.
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>
#include <fcntl.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "idl/child_process.hpp"

namespace hil::test {

using ChildProcess = hil::proc::ChildProcess;

// Directory of the project's executables (ctest sets HIL_BIN_DIR; falls back to build/bin).
inline std::string bin_dir() {
  const char* d = std::getenv("HIL_BIN_DIR");
  return d ? d : "build/bin";
}
inline std::string source_dir() {
  const char* d = std::getenv("HIL_SOURCE_DIR");
  return d ? d : ".";
}

// A DDS domain id unique to this test process, so tests that ctest runs in parallel do not see each other.
inline int unique_domain_id() { return 1 + static_cast<int>(::getpid() % 200); }

}  // namespace hil::test
