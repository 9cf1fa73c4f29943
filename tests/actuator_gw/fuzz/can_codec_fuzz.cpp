// Fuzz target of the CAN codec and the device state machine (libFuzzer entry point).
//
// Input layout: bytes 0..3 the SocketCAN can_id (little-endian; bit 31 extended, bit 30 remote, bit 29 error
// frame), byte 4 the DLC (low nibble, 9..15 are invalid on purpose), bytes 5.. the data (up to 8).
// Properties checked (abort on violation, which libFuzzer and the replay test report):
//   - decode() never crashes and either succeeds or gives a non-empty reason;
//   - a frame that decodes re-encodes to exactly the same frame (the codec is canonical), and the message
//     decodes back to itself;
//   - a control word from a decoded RPDO keeps the device state machine in a valid state.
// Built with clang -fsanitize=fuzzer when clang++ is installed (target can_codec_fuzzer), and replayed over
// the corpus under tests/actuator_gw/fuzz/corpus by can_codec_replay_test in every ctest run.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/device_state_machine.hpp"

namespace {
constexpr uint32_t kEffFlag = 0x80000000u;
constexpr uint32_t kRtrFlag = 0x40000000u;
constexpr uint32_t kErrFlag = 0x20000000u;
constexpr uint32_t kEffMask = 0x1FFFFFFFu;
constexpr std::size_t kHeaderBytes = 5;

[[noreturn]] void violated(const char* what, const hil::can::CanFrame& f) {
  std::fprintf(stderr, "fuzz property violated: %s; frame %s\n", what, hil::can::describe(f).c_str());
  std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  using namespace hil::can;
  if (size < kHeaderBytes) return 0;
  uint32_t raw_id = 0;
  std::memcpy(&raw_id, data, sizeof raw_id);
  CanFrame f;
  f.extended = raw_id & kEffFlag;
  f.remote = raw_id & kRtrFlag;
  f.error = raw_id & kErrFlag;
  f.id = raw_id & kEffMask;
  f.dlc = data[4] & 0x0F;
  const std::size_t n = std::min<std::size_t>({size - kHeaderBytes, kMaxDataBytes, std::size_t{f.dlc}});
  std::memcpy(f.data.data(), data + kHeaderBytes, n);

  if (f.error) {
    const BusErrorReport r = classify_error_frame(f);
    if (r.text.empty()) violated("error frame report without text", f);
  }
  DecodeLimits narrow;
  narrow.force_limit_N = 100000;
  for (const DecodeLimits& limits : {DecodeLimits{}, narrow}) {
    const DecodeResult r = decode(f, limits);
    if (!r.ok()) {
      if (r.reason.empty() || r.message) violated("rejection without reason or with a message", f);
      continue;
    }
    if (!r.message) violated("success without message", f);
    const CanFrame again = encode(*r.message);
    if (!(again == f)) violated("re-encoding differs from the frame", f);
    const DecodeResult back = decode(again, limits);
    if (!back.ok() || !(*back.message == *r.message)) violated("message does not decode back to itself", f);
    if (const auto* rpdo = std::get_if<Rpdo>(&*r.message)) {
      DeviceStateMachine sm;
      sm.set_fault_causes(rpdo->control.counter & 1, rpdo->control.counter & 2);
      sm.apply(rpdo->control);
      if (static_cast<uint8_t>(sm.state()) > kMaxDeviceStateCode) violated("invalid device state", f);
      if (sm.pressure_loss() && sm.state() != DeviceState::kFaultDisabled) violated("pressure loss not disabled", f);
    }
  }
  return 0;
}
