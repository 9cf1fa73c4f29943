# bench_scaling: assembly, plant, MHE, MPC and OCP costs for the 6- to 48-storey towers in one run
# (docs/scaling.md); plot_scaling.py draws its JSON.
hil_add_bench(bench_scaling SOURCES bench_scaling.cpp
  DEPS hil_model hil_plant_sim hil_estimator hil_mpc_controller hil_idl_headers nlohmann_json::nlohmann_json
       CLI11::CLI11 spdlog::spdlog)
# bench_estimator_load: the estimators' error under continuous excitation with and without unknown-load states
# (docs/estimator.md, "Unknown loads"); it takes plant_sim's loads and their options, so it lives here, a layer
# above both components.
hil_add_bench(bench_estimator_load SOURCES bench_estimator_load.cpp
  DEPS hil_estimator hil_estimator_options hil_plant_options hil_plant_sim hil_idl_headers nlohmann_json::nlohmann_json
       CLI11::CLI11)
# discovery_peer: one participant that times the discovery of N peers on test/discovery (docs/scaling.md,
# "Discovery and load"; deploy/scenarios/discovery-12.toml starts a dozen across two hosts).
hil_add_executable(discovery_peer SOURCES discovery_peer.cpp DEPS hil_dds CLI11::CLI11 nlohmann_json::nlohmann_json)
