#include "mpc/mpc_dds_io.hpp"

#include <utility>

#include <spdlog/spdlog.h>

#include "idl/sample_checks.hpp"
#include "model/model_identity.hpp"

namespace hil::mpc {

DdsMpcIo::DdsMpcIo(hil::dds::Participant& participant, const hil::model::PhModel& model, bool state_from_truth,
                   const std::atomic<bool>& stop)
    : stop_(stop),
      own_matrix_hash_(hil::model::matrix_hash(model)),
      n_state_(static_cast<std::size_t>(model.n_state())),
      n_actuators_(static_cast<std::size_t>(model.n_inputs())),
      actuator_state_(participant, hil::dds::topics::kActuatorState),
      command_(participant, hil::dds::topics::kCommand),
      diagnostics_(participant, hil::dds::topics::kMpcDiagnostics),
      info_(participant, hil::dds::topics::kModelInfo),
      health_(participant, "mpc"),
      actuator_health_(participant, hil::dds::topics::kActuatorHealth) {
  if (state_from_truth) truth_.emplace(participant, hil::dds::topics::kTruth);
  else estimate_.emplace(participant, hil::dds::topics::kEstimate);
}

bool DdsMpcIo::next_state(hil::msg::StateEstimate& state, std::chrono::milliseconds wait) {
  if (estimate_) return wait.count() > 0 ? estimate_->take(state, wait) : estimate_->take(state);
  // plant/truth as a StateEstimate with x only (no std_dev: the loop's check is then that of x alone).
  hil::msg::PlantTruth t;
  if (!(wait.count() > 0 ? truth_->take(t, wait) : truth_->take(t))) return false;
  state = hil::msg::StateEstimate();
  state.stamp_ns(t.stamp_ns());
  state.seq(t.seq());
  state.x(std::move(t.x()));
  return true;
}

std::optional<std::string> DdsMpcIo::model_info_mismatch() {
  hil::msg::ModelInfo info;
  if (info_checked_ || !info_.take(info)) return std::nullopt;
  info_checked_ = true;
  if (auto why = hil::dds::check_model_info_matches(info, own_matrix_hash_, n_state_, n_actuators_)) return why;
  spdlog::info("mpc: model/info matches this model (matrix hash {})", own_matrix_hash_);
  return std::nullopt;
}

void DdsMpcIo::publish_health(const hil::msg::HealthEvent& e) {
  health_.report(e.stamp_ns(), e.severity(), e.code(), e.text(), e.actuators());
}

}  // namespace hil::mpc
