# tests of estimator (see tests/CMakeLists.txt for the convention)
