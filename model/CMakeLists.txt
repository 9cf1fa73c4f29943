# The building model shared by plant_sim, estimator and mpc.
hil_add_library(hil_model
  SOURCES ph_model.cpp fem_elements.cpp building.cpp
  DEPS Eigen3::Eigen tomlplusplus::tomlplusplus)
