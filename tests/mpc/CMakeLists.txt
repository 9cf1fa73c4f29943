# tests of mpc (see tests/CMakeLists.txt for the convention)
