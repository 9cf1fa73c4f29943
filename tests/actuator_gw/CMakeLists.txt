# tests of actuator_gw (see tests/CMakeLists.txt for the convention)
