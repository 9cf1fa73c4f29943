#include "mpc/mpc_dds_io.hpp"

#include <cstddef>
#include <utility>

#include "model/model_identity.hpp"

namespace hil::mpc {

DdsMpcIo::DdsMpcIo(hil::dds::Process& process, const hil::model::PhModel& model, bool state_from_truth)
    : process_(process),
      actuator_state_(process.participant(), hil::dds::topics::kActuatorState),
      command_(process.participant(), hil::dds::topics::kCommand),
      diagnostics_(process.participant(), hil::dds::topics::kMpcDiagnostics),
      model_info_(process, {hil::model::matrix_hash(model), static_cast<std::size_t>(model.n_state()),
                            static_cast<std::size_t>(model.n_inputs())}),
      actuator_health_(process.participant(), hil::dds::topics::kActuatorHealth) {
  if (state_from_truth) truth_.emplace(process.participant(), hil::dds::topics::kTruth);
  else estimate_.emplace(process.participant(), hil::dds::topics::kEstimate);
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

void DdsMpcIo::publish_health(const hil::msg::HealthEvent& e) {
  process_.health().report(e.stamp_ns(), e.severity(), e.code(), e.text(), e.actuators());
}

}  // namespace hil::mpc
