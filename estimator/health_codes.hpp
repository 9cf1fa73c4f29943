#pragma once
// The estimator's HealthEvent codes on system/health (source "estimator") and its exit codes.
#include <cstdint>

namespace hil::estimator {

enum HealthCode : uint32_t {
  kHealthStarted = 6000,        // info: method, model, window, input source
  kHealthFrameRejected = 6001,  // error: a plant/sensors frame failed its check (idl/sample_checks.hpp)
  kHealthInputRejected = 6002,  // error: an actuators/state or mpc/command sample failed its check
  kHealthModelMismatch = 6003,  // fatal: model/info differs from the estimator's model; it exits with 3
  kHealthFinished = 6004,       // info: summary JSON (estimates, rejected frames and inputs)
  kHealthOutliers = 6005,       // warning: readings the MHE's robust loss down-weighted (spikes)
  kHealthSensorsInvalid = 6006, // warning: readings flagged invalid or lost frames (dropout)
  kHealthSensorsValid = 6007,   // info: every reading valid again for kRecoveryFrames frames
  kHealthJoinedRunning = 6008,  // warning: started in a running loop (a restart): estimates resume at a later t
  kHealthReadersMissing = 6009, // warning: fewer estimator/state readers than --wait-estimate-readers at start
};

// Exit codes of the estimator process: 0 done, 1 bad arguments or files (or any other error), 3 model mismatch.
inline constexpr int kExitModelMismatch = 3;

}  // namespace hil::estimator
