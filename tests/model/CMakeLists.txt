hil_add_test(ph_model_test SOURCES ph_model_test.cpp DEPS hil_model LABELS model)
hil_add_test(building_test SOURCES building_test.cpp DEPS hil_model LABELS model)
hil_add_test(reduction_test SOURCES reduction_test.cpp DEPS hil_model LABELS model)
