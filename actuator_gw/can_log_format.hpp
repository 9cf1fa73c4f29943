#pragma once
// The bus log's line format: candump's log format (can-utils, `candump -L`), as the launcher's bus log
// (deploy/launcher/hil/buslog.py) and its readers (deploy/launcher/hil/report.py, tests/deploy/bus_log_test.py,
// python3-can's CanutilsLogReader) parse it:
//
//   (1700000000.123456) vcan0 181#0100C8000000E803      data frame, standard id (3 hex digits)
//   (1700000000.123456) vcan0 1FFFFFFF#0102             extended id (8 hex digits)
//   (1700000000.123456) vcan0 080#                      DLC 0
//   (1700000000.123456) vcan0 123#R   123#R4            remote frame, its DLC when not 0
//   (1700000000.123456) vcan0 20000004#0000080000000000 error frame: CAN_ERR_FLAG | its class bits, 8 bytes
//
// The stamp is the kernel's receive time (CLOCK_REALTIME) in seconds with microseconds (truncated, as
// SO_TIMESTAMP's timeval), the seconds zero-padded to 10 digits; hex in upper case. With several interfaces
// in one log candump right-aligns the names to the longest one (name_width). Pure: no sockets, no I/O.
#include <cstdint>
#include <string>
#include <string_view>

#include "actuator_gw/can_frame.hpp"

namespace hil::can {

// Appends one line (with its '\n') for `frame` received at stamp_ns on interface `iface` to `out`.
void append_candump_line(std::string& out, int64_t stamp_ns, std::string_view iface, const CanFrame& frame,
                         std::size_t name_width = 0);

}  // namespace hil::can
