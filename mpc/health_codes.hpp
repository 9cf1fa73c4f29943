#pragma once
// HealthEvent codes the mpc publishes on system/health (source "mpc"), and its exit code on a model mismatch:
// the registry's (idl/registry.hpp; docs/registry.md lists them with their meaning). mpc/mpc_loop.hpp says when
// each one is reported.
#include "idl/registry.hpp"

namespace hil::mpc {

using namespace hil::codes::mpc;  // kHealthMpcStarted (7000) ... kHealthMpcReadersMissing (7011)

inline constexpr int kExitModelMismatch = hil::exit_code::kModelMismatch;  // after kHealthMpcModelMismatch

}  // namespace hil::mpc
