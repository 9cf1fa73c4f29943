# Tests of plant_sim (tests/<component>/<file>_test.cpp, one GoogleTest executable per file).
hil_add_test(plant_integrator_test SOURCES integrator_test.cpp DEPS hil_plant_sim LABELS plant_sim TIMEOUT 300 UNIT)
hil_add_executable(plant_instant_responder SOURCES instant_responder.cpp DEPS hil_dds CLI11::CLI11 nlohmann_json::nlohmann_json)
hil_add_test(plant_units_test SOURCES plant_units_test.cpp DEPS hil_plant_sim LABELS plant_sim TIMEOUT 120 UNIT)
hil_add_test(plant_excitation_test SOURCES excitation_test.cpp DEPS hil_plant_options hil_plant_sim LABELS plant_sim TIMEOUT 60 UNIT)
hil_add_test(plant_lockstep_dds_test SOURCES plant_lockstep_dds_test.cpp DEPS hil_dds LABELS plant_sim dds TIMEOUT 300)
add_dependencies(plant_lockstep_dds_test plant_sim plant_instant_responder)
hil_add_test(plant_realtime_dds_test SOURCES plant_realtime_dds_test.cpp DEPS hil_dds LABELS plant_sim dds TIMEOUT 300 TSAN)
add_dependencies(plant_realtime_dds_test plant_sim plant_instant_responder)
