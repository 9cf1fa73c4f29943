# The building model shared by plant_sim, estimator and mpc: building files (TOML) -> FEM -> port-Hamiltonian
# model, modal reduction, MAT import/export; plus the hil-model tool.
hil_add_library(hil_model
  SOURCES ph_model.cpp fem_elements.cpp building.cpp reduction.cpp mat_io.cpp toml_text.cpp model_identity.cpp tower.cpp
  DEPS hil_idl_headers Eigen3::Eigen tomlplusplus::tomlplusplus PkgConfig::MATIO)
hil_add_executable(hil-model SOURCES hil_model_main.cpp DEPS hil_model hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11)
hil_add_bench(bench_model SOURCES bench_model.cpp DEPS hil_model hil_idl_headers nlohmann_json::nlohmann_json)
