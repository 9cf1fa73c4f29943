#pragma once
// Test support for multi-process tests: the project's child process (idl/child_process.hpp, shared with
// bench_gateway) and where ctest puts the executables and the sources.
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>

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

// A DDS domain id that no other process of this machine holds while this test runs, so tests and scenarios
// that ctest runs in parallel never see each other: the first free one of 1..232 from a pid-based start, held by
// an flock on /tmp/hil-dds-domains/D.lock for the life of the process (the kernel drops it when the process
// ends, crashed or not). hil-launch claims its runs' domains the same way (deploy/launcher/hil/domains.py).
// Before, the pid alone chose it (1 + pid % 200 here, 20 + pid % 200 in hil-launch): two runs at a time met on
// one domain about once in 200 pairs. The same id on every call.
inline int unique_domain_id() {
  static const int id = [] {
    constexpr int kMaxDomain = 232;  // Fast DDS's port mapping ends there
    const std::string dir = "/tmp/hil-dds-domains";
    if (::mkdir(dir.c_str(), 01777) == 0) ::chmod(dir.c_str(), 01777);
    const int start = static_cast<int>(::getpid() % 200);
    for (int i = 0; i < kMaxDomain; ++i) {
      const int d = 1 + (start + i) % kMaxDomain;
      const std::string path = dir + "/" + std::to_string(d) + ".lock";
      const int fd = ::open(path.c_str(), O_RDONLY | O_CREAT | O_CLOEXEC, 0666);  // flock needs no write
      if (fd < 0) continue;
      if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return d;  // fd stays open: held until this process ends
      ::close(fd);
    }
    return 1 + start;  // every domain held (or no /tmp): the pid's choice
  }();
  return id;
}

}  // namespace hil::test
