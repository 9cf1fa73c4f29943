# DDS-side fault scenarios: hil_add_scenario_test(...) lines (see CMakeLists.txt).
