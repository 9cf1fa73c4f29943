# estimator: the moving-horizon estimator on Ceres and its Kalman-filter baseline (library hil_estimator),
# the estimator process's protocol (library hil_estimator_loop: EstimatorLoop behind EstimatorIo, no DDS),
# the estimator process, bench_estimator (bench_estimator_load, which needs plant_sim's loads, is in deploy/scaling).
hil_add_library(hil_estimator
  SOURCES estimation_model.cpp steady_state_gain.cpp kalman_filter.cpp mhe.cpp simulation.cpp
  DEPS hil_model Ceres::ceres Eigen3::Eigen)
hil_add_library(hil_estimator_loop SOURCES estimator_loop.cpp
  DEPS hil_estimator hil_idl_types hil_sample_checks hil_health hil_idl_headers nlohmann_json::nlohmann_json
  spdlog::spdlog)
hil_add_library(hil_estimator_options SOURCES estimator_options.cpp DEPS hil_estimator_loop CLI11::CLI11)
hil_add_executable(estimator SOURCES estimator_main.cpp estimator_dds_io.cpp
  DEPS hil_estimator_options hil_estimator_loop hil_process_startup hil_dds CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_estimator SOURCES bench_estimator.cpp
  DEPS hil_estimator hil_estimator_options hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11)
