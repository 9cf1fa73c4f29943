# estimator: the moving-horizon estimator on Ceres and its Kalman-filter baseline (library hil_estimator),
# the estimator process, and bench_estimator.
hil_add_library(hil_estimator
  SOURCES estimation_model.cpp steady_state_gain.cpp kalman_filter.cpp mhe.cpp simulation.cpp
  DEPS hil_model Ceres::ceres Eigen3::Eigen)
hil_add_executable(estimator SOURCES estimator_main.cpp DEPS hil_realtime hil_estimator hil_dds hil_sample_checks CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_estimator SOURCES bench_estimator.cpp DEPS hil_estimator CLI11::CLI11)
