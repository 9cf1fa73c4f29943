# Fuzz targets of the input boundaries (the CAN codec's lives with actuator_gw's tests).
hil_add_fuzz(building
  ENTRY ${CMAKE_CURRENT_SOURCE_DIR}/building_fuzz.cpp
  LIBS hil_model
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/building)

# The scenario parser of hil-launch (Python): seeded mutations of the shipped scenarios.
add_test(NAME scenario_fuzz_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scenario_fuzz.py 5000)
set_tests_properties(scenario_fuzz_test PROPERTIES TIMEOUT 300 LABELS fuzz)

# DDS sample decoding (the generated PubSubTypes) and validation (idl/sample_checks.hpp). The seed corpus is
# written by make_dds_corpus.py (hand-serialized CDR, one file per case).
hil_add_fuzz(dds_sample
  ENTRY ${CMAKE_CURRENT_SOURCE_DIR}/dds_sample_fuzz.cpp
  LIBS hil_sample_checks hil_idl_types
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/dds_sample)
