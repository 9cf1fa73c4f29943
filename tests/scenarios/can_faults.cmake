# CAN-side fault scenarios: hil_add_scenario_test(... VCAN) lines (see CMakeLists.txt).
