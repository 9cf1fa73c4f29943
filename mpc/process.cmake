# The receding-horizon controller (library, no DDS) and the mpc process. Included from the root
# CMakeLists.txt after mpc/ (kept apart from mpc/CMakeLists.txt while the OCP library evolves).
hil_add_library(hil_mpc_controller
  SOURCES ${CMAKE_SOURCE_DIR}/mpc/mpc_controller.cpp
  DEPS hil_mpc_ocp hil_model)
hil_add_executable(mpc
  SOURCES ${CMAKE_SOURCE_DIR}/mpc/mpc_main.cpp
  DEPS hil_mpc_controller hil_dds CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_mpc
  SOURCES ${CMAKE_SOURCE_DIR}/mpc/bench_mpc.cpp
  DEPS hil_mpc_controller CLI11::CLI11)
