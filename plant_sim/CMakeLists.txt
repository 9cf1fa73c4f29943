# plant_sim: the SUNDIALS plant simulator (library hil_plant_sim), its DDS ports (hil_plant_dds), the plant_sim
# process, bench_plant.
hil_add_library(hil_plant_sim
  SOURCES integrator.cpp integrator_cvodes.cpp integrator_arkode.cpp integrator_modal.cpp fast_kernels.cpp loads.cpp excitation.cpp sensors.cpp force_input.cpp plant_loop.cpp model_identity.cpp
  DEPS hil_model hil_idl_types hil_sample_checks hil_health Eigen3::Eigen spdlog::spdlog nlohmann_json::nlohmann_json
       SUNDIALS::cvodes_shared SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared
       SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared
       SUNDIALS::sunmatrixband_shared SUNDIALS::sunlinsolband_shared)
# PlantLoop's ports on DDS (plant_dds_io.hpp), through the shared start-up (idl/process_startup.hpp).
hil_add_library(hil_plant_dds SOURCES plant_dds_io.cpp DEPS hil_plant_sim hil_process_startup hil_dds spdlog::spdlog)
# plant_sim's options (plant_options.hpp: the process's command line and its translation into PlantConfig and
# IntegratorOptions; load_options.hpp: the load, initial-state and force-input options), shared with the tests.
hil_add_library(hil_plant_options SOURCES load_options.cpp plant_options.cpp DEPS hil_plant_sim CLI11::CLI11)
hil_add_executable(plant_sim SOURCES plant_sim_main.cpp
  DEPS hil_plant_dds hil_plant_options hil_plant_sim hil_process_startup hil_idl_headers CLI11::CLI11 spdlog::spdlog)
hil_add_bench(bench_plant SOURCES bench_plant.cpp DEPS hil_plant_sim nlohmann_json::nlohmann_json spdlog::spdlog)
hil_add_bench(bench_timer IN_ALL SOURCES bench_timer.cpp  # IN_ALL: real-time scenarios run it (their timer floor)
  DEPS hil_plant_sim hil_realtime nlohmann_json::nlohmann_json CLI11::CLI11)
