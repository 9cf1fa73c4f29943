# Fuzz targets of the input boundaries (the CAN codec's lives with actuator_gw's tests).
hil_add_fuzz(building
  ENTRY ${CMAKE_CURRENT_SOURCE_DIR}/building_fuzz.cpp
  LIBS hil_model
  CLANG_SOURCES ${CMAKE_SOURCE_DIR}/model/ph_model.cpp ${CMAKE_SOURCE_DIR}/model/fem_elements.cpp
                ${CMAKE_SOURCE_DIR}/model/building.cpp ${CMAKE_SOURCE_DIR}/model/reduction.cpp
                ${CMAKE_SOURCE_DIR}/model/toml_text.cpp
  CLANG_FLAGS -I/usr/include/eigen3 -DNDEBUG
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/building)

# The scenario parser of hil-launch (Python): seeded mutations of the shipped scenarios.
add_test(NAME scenario_fuzz_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scenario_fuzz.py 5000)
set_tests_properties(scenario_fuzz_test PROPERTIES TIMEOUT 300 LABELS fuzz)

# DDS sample decoding (the generated PubSubTypes) and validation (idl/sample_checks.hpp). The seed corpus is
# written by make_dds_corpus.py (hand-serialized CDR, one file per case).
hil_add_fuzz(dds_sample
  ENTRY ${CMAKE_CURRENT_SOURCE_DIR}/dds_sample_fuzz.cpp
  LIBS hil_sample_checks
  CLANG_SOURCES ${CMAKE_SOURCE_DIR}/idl/sample_checks.cpp ${CMAKE_BINARY_DIR}/idl/hil_types.cxx
                ${CMAKE_BINARY_DIR}/idl/hil_typesPubSubTypes.cxx
  CLANG_FLAGS -I${CMAKE_BINARY_DIR}
  CLANG_LIBS -lfastrtps -lfastcdr
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/dds_sample)
