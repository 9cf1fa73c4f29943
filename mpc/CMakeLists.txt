# mpc: the paper's OCPs, the fast structured solver, the Ipopt reference and the paper study (no DDS in
# hil_mpc_ocp), the hil-ocp tool and its benchmark.
hil_add_library(hil_mpc_ocp
  SOURCES ocp.cpp ocp_solver.cpp ipopt_reference.cpp paper_study.cpp plots.cpp
  DEPS hil_model Eigen3::Eigen PkgConfig::IPOPT)
hil_add_executable(hil-ocp SOURCES hil_ocp_main.cpp DEPS hil_mpc_ocp CLI11::CLI11)
hil_add_bench(bench_ocp SOURCES bench_ocp.cpp DEPS hil_mpc_ocp CLI11::CLI11)

# The receding-horizon controller (library, no DDS), the mpc process and its benchmark.
hil_add_library(hil_mpc_controller SOURCES mpc_controller.cpp DEPS hil_mpc_ocp hil_model)
# The mpc process's logic behind its I/O port (mpc_loop.hpp; no DDS), and the process: options and wiring
# (mpc_main.cpp) with the port over DDS (mpc_dds_io.cpp).
hil_add_library(hil_mpc_loop SOURCES mpc_loop.cpp DEPS hil_mpc_controller hil_health hil_sample_checks spdlog::spdlog)
hil_add_executable(mpc SOURCES mpc_main.cpp mpc_dds_io.cpp DEPS hil_mpc_loop hil_realtime hil_dds hil_sample_checks CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_mpc SOURCES bench_mpc.cpp DEPS hil_mpc_controller CLI11::CLI11)
