#include "actuator_gw/can_log_format.hpp"

namespace hil::can {
namespace {

constexpr char kHex[] = "0123456789ABCDEF";
constexpr uint32_t kErrFlag = 0x20000000U;  // CAN_ERR_FLAG (linux/can.h); this file needs no kernel header
constexpr uint32_t kErrMask = 0x1FFFFFFFU;  // CAN_ERR_MASK
constexpr uint32_t kEffMask = 0x1FFFFFFFU;  // CAN_EFF_MASK
constexpr uint32_t kSffMask = 0x7FFU;       // CAN_SFF_MASK

void put_hex(std::string& out, uint64_t v, int digits) {
  for (int i = digits - 1; i >= 0; --i) out.push_back(kHex[(v >> (4 * i)) & 0xF]);
}

void put_dec(std::string& out, uint64_t v, int min_digits) {
  char tmp[24];
  int n = 0;
  do {
    tmp[n++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v != 0);
  for (int i = n; i < min_digits; ++i) out.push_back('0');
  while (n > 0) out.push_back(tmp[--n]);
}

}  // namespace

void append_candump_line(std::string& out, int64_t stamp_ns, std::string_view iface, const CanFrame& frame,
                         std::size_t name_width) {
  const uint64_t ns = stamp_ns < 0 ? 0 : static_cast<uint64_t>(stamp_ns);
  out.push_back('(');
  put_dec(out, ns / 1000000000ULL, 10);  // "%010lu.%06lu"
  out.push_back('.');
  put_dec(out, (ns % 1000000000ULL) / 1000ULL, 6);
  out += ") ";
  for (std::size_t i = iface.size(); i < name_width; ++i) out.push_back(' ');  // "%*s"
  out.append(iface.data(), iface.size());
  out.push_back(' ');
  const unsigned len = frame.dlc > kMaxDataBytes ? static_cast<unsigned>(kMaxDataBytes) : frame.dlc;
  if (frame.error) {
    put_hex(out, kErrFlag | (frame.id & kErrMask), 8);
  } else if (frame.extended) {
    put_hex(out, frame.id & kEffMask, 8);
  } else {
    put_hex(out, frame.id & kSffMask, 3);
  }
  out.push_back('#');
  if (frame.remote && !frame.error) {  // "R", and the requested DLC when it is not 0
    out.push_back('R');
    if (len != 0) out.push_back(kHex[len]);
  } else {
    for (unsigned i = 0; i < len; ++i) put_hex(out, frame.data[i], 2);
  }
  out.push_back('\n');
}

}  // namespace hil::can
