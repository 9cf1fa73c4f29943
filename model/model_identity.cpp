#include "model/model_identity.hpp"

#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <vector>

namespace hil::model {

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

std::string matrix_hash(const PhModel& model) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (const Eigen::MatrixXd* m : {&model.J, &model.R, &model.Q, &model.B}) {
    const int64_t dims[2] = {static_cast<int64_t>(m->rows()), static_cast<int64_t>(m->cols())};
    h = fnv1a64(dims, sizeof dims, h);
    h = fnv1a64(m->data(), sizeof(double) * static_cast<size_t>(m->size()), h);
  }
  return hex64(h);
}

}  // namespace hil::model
