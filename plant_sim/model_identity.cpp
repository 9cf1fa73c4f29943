#include "plant_sim/model_identity.hpp"

#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <vector>

namespace hil::plant {

uint64_t fnv1a64(const void* data, size_t size, uint64_t state) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    state ^= bytes[i];
    state *= 0x100000001b3ULL;
  }
  return state;
}

std::string hex64(uint64_t value) {
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(value));
  return buffer;
}

std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("model identity: cannot read building file '" + path + "'");
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return hex64(fnv1a64(bytes.data(), bytes.size()));
}

std::string matrix_hash(const model::PhModel& model) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (const Eigen::MatrixXd* m : {&model.J, &model.R, &model.Q, &model.B}) {
    const int64_t dims[2] = {static_cast<int64_t>(m->rows()), static_cast<int64_t>(m->cols())};
    h = fnv1a64(dims, sizeof dims, h);
    h = fnv1a64(m->data(), sizeof(double) * static_cast<size_t>(m->size()), h);
  }
  return hex64(h);
}

hil::msg::ModelInfo make_model_info(const model::PhModel& model, const std::string& building_file,
                                    double control_period_s, double sensor_period_s) {
  hil::msg::ModelInfo info;
  info.building_name(model.name);
  info.building_hash(building_file.empty() ? std::string("none") : file_hash(building_file));
  info.matrix_hash(matrix_hash(model));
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
