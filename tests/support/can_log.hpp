// Test support for the vcan tests: where can-utils and iproute2 live, and candump's log format parsed into
// CanFrames (actuator_gw/can_frame.hpp), so that a test can decode every frame that was on the bus.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "actuator_gw/can_frame.hpp"

namespace hil::test {

// The absolute path of a system tool (the user-mode guest's PATH can be minimal), else the bare name.
inline std::string tool(const std::string& name) {
  for (const char* dir : {"/usr/bin/", "/usr/sbin/", "/bin/", "/sbin/"}) {
    const std::string p = std::string(dir) + name;
    if (::access(p.c_str(), X_OK) == 0) return p;
  }
  return name;
}

inline bool vcan_present() { return std::system((tool("ip") + " link show vcan0 >/dev/null 2>&1").c_str()) == 0; }

struct LoggedFrame {
  int64_t stamp_ns = 0;  // candump's receive time (CLOCK_REALTIME)
  std::string interface;
  hil::can::CanFrame frame;
};

// Parses candump -L lines: "(1700000000.123456) vcan0 201#0300E8030000".
inline std::vector<LoggedFrame> parse_candump_log(const std::string& path) {
  std::vector<LoggedFrame> out;
  std::ifstream in(path);
  std::string stamp, iface, body;
  while (in >> stamp >> iface >> body) {
    const auto hash = body.find('#');
    if (hash == std::string::npos) continue;
    LoggedFrame f;
    f.stamp_ns = static_cast<int64_t>(std::stod(stamp.substr(1, stamp.size() - 2)) * 1e9);
    f.interface = iface;
    f.frame.id = static_cast<uint32_t>(std::stoul(body.substr(0, hash), nullptr, 16));
    f.frame.extended = hash > 3;
    const std::string data = body.substr(hash + 1);
    if (!data.empty() && data[0] == 'R') {
      f.frame.remote = true;
    } else {
      f.frame.dlc = static_cast<uint8_t>(std::min<std::size_t>(data.size() / 2, hil::can::kMaxDataBytes));
      for (std::size_t i = 0; i < f.frame.dlc; ++i)
        f.frame.data[i] = static_cast<uint8_t>(std::stoul(data.substr(2 * i, 2), nullptr, 16));
    }
    out.push_back(f);
  }
  return out;
}

}  // namespace hil::test
