# tests of plant_sim (see tests/CMakeLists.txt for the convention)
