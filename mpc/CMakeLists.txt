# mpc: the paper's OCPs and the fast structured solver (hil_mpc_ocp: what the controller needs; no DDS, no
# Ipopt), the Ipopt reference solver (hil_mpc_ipopt), the paper study (hil_mpc_study) and its gnuplot figures
# (hil_mpc_plots), the hil-ocp tool and its benchmark. The controller and the mpc process link none of the last three.
hil_add_library(hil_mpc_ocp SOURCES ocp.cpp ocp_solver.cpp DEPS hil_model Eigen3::Eigen)
hil_add_library(hil_mpc_ipopt SOURCES ipopt_reference.cpp DEPS hil_mpc_ocp PkgConfig::IPOPT)
hil_add_library(hil_mpc_study SOURCES paper_study.cpp DEPS hil_mpc_ocp hil_model)
hil_add_library(hil_mpc_plots SOURCES plots.cpp DEPS hil_mpc_study)
hil_add_executable(hil-ocp SOURCES hil_ocp_main.cpp
  DEPS hil_mpc_study hil_mpc_plots hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11)
hil_add_bench(bench_ocp SOURCES bench_ocp.cpp DEPS hil_mpc_ipopt hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11)

# The receding-horizon controller (library, no DDS), the mpc process and its benchmark.
hil_add_library(hil_mpc_controller SOURCES mpc_controller.cpp DEPS hil_mpc_ocp hil_model)
# The mpc process's logic behind its I/O port (mpc_loop.hpp; no DDS), its options and their translation into
# the controller's and the loop's configuration (mpc_options.hpp; no DDS, shared with the tests), and the
# process: wiring (mpc_main.cpp) with the port over DDS (mpc_dds_io.cpp).
hil_add_library(hil_mpc_loop SOURCES mpc_loop.cpp
  DEPS hil_mpc_controller hil_health hil_sample_checks hil_idl_headers nlohmann_json::nlohmann_json spdlog::spdlog)
hil_add_library(hil_mpc_options SOURCES mpc_options.cpp DEPS hil_mpc_loop hil_model hil_idl_headers CLI11::CLI11)
hil_add_executable(mpc SOURCES mpc_main.cpp mpc_dds_io.cpp
  DEPS hil_mpc_options hil_mpc_loop hil_process_startup hil_dds CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_mpc SOURCES bench_mpc.cpp
  DEPS hil_mpc_controller hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11)
