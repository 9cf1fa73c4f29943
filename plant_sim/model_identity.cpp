#include "plant_sim/model_identity.hpp"

#include <vector>

#include "model/model_identity.hpp"

namespace hil::plant {

hil::msg::ModelInfo make_model_info(const model::PhModel& model, const std::string& building_file,
                                    double control_period_s, double sensor_period_s) {
  hil::msg::ModelInfo info;
  info.building_name(model.name);
  info.building_hash(building_file.empty() ? std::string("none") : model::file_hash(building_file));
  info.matrix_hash(model::matrix_hash(model));
  info.n_dof(static_cast<uint32_t>(model.n_dof()));
  info.n_state(static_cast<uint32_t>(model.n_state()));
  info.n_actuators(static_cast<uint32_t>(model.n_inputs()));
  info.n_sensors(static_cast<uint32_t>(model.n_sensors()));
  std::vector<std::string> actuators, sensors;
  std::vector<double> limits;
  for (int i = 0; i < model.n_inputs(); ++i) {
    actuators.push_back(i < static_cast<int>(model.actuators.size()) ? model.actuators[i].name
                                                                     : "actuator" + std::to_string(i));
    limits.push_back(model.u_max.size() > i ? model.u_max[i] : 0.0);
  }
  for (int i = 0; i < model.n_sensors(); ++i)
    sensors.push_back(i < static_cast<int>(model.sensors.size()) ? model.sensors[i].name : "sensor" + std::to_string(i));
  info.actuator_names(actuators);
  info.force_max_N(limits);
  info.sensor_names(sensors);
  info.control_period_s(control_period_s);
  info.sensor_period_s(sensor_period_s);
  return info;
}

}  // namespace hil::plant
