// bench_model: what the model library costs on the paper tower (152 DOFs, 304 states): parsing and
// assembling the building file, the dense generalised eigenproblem, modal reduction with the file's default
// options, the midpoint discretisation of the full and the reduced model, and one midpoint step.
// Each figure is the median over several repetitions, in milliseconds (the step in microseconds).
// The last line is one JSON object.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "idl/json.hpp"
#include "model/building.hpp"
#include "model/reduction.hpp"

namespace {

constexpr int kRepetitions = 7;
constexpr int kSteps = 1000;
constexpr double kStep_s = 1.0 / 300.0;  // the paper's grid

double median_ms(const std::function<void()>& f) {
  std::vector<double> t;
  for (int i = 0; i < kRepetitions; ++i) {
    const auto a = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const char* src = std::getenv("HIL_SOURCE_DIR");
  const std::string path = argc > 1 ? argv[1] : std::string(src ? src : ".") + "/deploy/buildings/paper-6storey.toml";
  hil::model::Building building;
  hil::model::PhModel model;
  const double parse_ms = median_ms([&] { building = hil::model::parse_building_file(path); });
  const double assemble_ms = median_ms([&] { model = hil::model::assemble_model(building); });
  const double eig_ms = median_ms([&] { (void)hil::model::modal_analysis(model); });
  hil::model::ReducedModel red;
  const double reduce_ms = median_ms([&] { red = hil::model::reduce_modal(model, building.reduction); });
  hil::model::MidpointDiscretisation d_full, d_red;
  const double disc_full_ms = median_ms([&] { d_full = hil::model::discretise_midpoint(model, kStep_s); });
  const double disc_red_ms = median_ms([&] { d_red = hil::model::discretise_midpoint(red.model, kStep_s); });
  Eigen::VectorXd x = model.x0;
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(model.n_inputs());
  const double steps_ms = median_ms([&] {
    for (int k = 0; k < kSteps; ++k) x = d_full.step(x, u);
  });
  Eigen::VectorXd xr = red.model.x0;
  const double steps_red_ms = median_ms([&] {
    for (int k = 0; k < kSteps; ++k) xr = d_red.step(xr, u);
  });
  std::printf("model %s: %d DOFs, %d states; reduced %d states\n", model.name.c_str(), model.n_dof(), model.n_state(),
              red.order());
  std::printf("parse %.3f ms, assemble %.3f ms, eigenproblem %.3f ms, reduce %.3f ms\n", parse_ms, assemble_ms, eig_ms,
              reduce_ms);
  std::printf("midpoint discretisation: full %.3f ms, reduced %.3f ms; step: full %.3f us, reduced %.3f us\n",
              disc_full_ms, disc_red_ms, 1e3 * steps_ms / kSteps, 1e3 * steps_red_ms / kSteps);
  // Times to 4 decimals, the check value to 6 digits, as printf gave them (idl/json.hpp).
  using hil::json::rounded;
  hil::Json j;
  j["bench"] = "model";
  j["n_state"] = model.n_state();
  j["reduced_order"] = red.order();
  j["parse_ms"] = rounded(parse_ms, 4);
  j["assemble_ms"] = rounded(assemble_ms, 4);
  j["eigenproblem_ms"] = rounded(eig_ms, 4);
  j["reduce_ms"] = rounded(reduce_ms, 4);
  j["discretise_full_ms"] = rounded(disc_full_ms, 4);
  j["discretise_reduced_ms"] = rounded(disc_red_ms, 4);
  j["step_full_us"] = rounded(1e3 * steps_ms / kSteps, 4);
  j["step_reduced_us"] = rounded(1e3 * steps_red_ms / kSteps, 4);
  j["check_H_end_J"] = hil::json::significant(hil::model::hamiltonian(model, x), 6);
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
