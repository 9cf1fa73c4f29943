hil_add_test(ph_model_test SOURCES ph_model_test.cpp DEPS hil_model LABELS model)
