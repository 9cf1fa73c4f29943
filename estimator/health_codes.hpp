#pragma once
// The estimator's HealthEvent codes on system/health (source "estimator") and its exit code on a model
// mismatch: the registry's (idl/registry.hpp; docs/registry.md lists them with their meaning).
#include "idl/registry.hpp"

namespace hil::estimator {

using namespace hil::codes::estimator;  // kHealthStarted (6000) ... kHealthReadersMissing (6009)

inline constexpr int kExitModelMismatch = hil::exit_code::kModelMismatch;

}  // namespace hil::estimator
