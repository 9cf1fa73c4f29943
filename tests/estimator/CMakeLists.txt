# tests of the estimator (see tests/CMakeLists.txt for the convention)
hil_add_test(estimator_numerics_test SOURCES estimator_numerics_test.cpp DEPS hil_estimator LABELS estimator UNIT)
hil_add_test(estimator_accuracy_test SOURCES estimator_accuracy_test.cpp DEPS hil_estimator LABELS estimator UNIT)
hil_add_test(estimator_unknown_load_test SOURCES estimator_unknown_load_test.cpp DEPS hil_estimator
  LABELS estimator UNIT)
hil_add_test(force_history_test SOURCES force_history_test.cpp DEPS hil_estimator hil_sample_checks LABELS estimator UNIT)
hil_add_test(estimator_process_test SOURCES estimator_process_test.cpp DEPS hil_estimator hil_dds LABELS estimator
  TIMEOUT 300)
add_dependencies(estimator_process_test estimator)
hil_add_test(estimator_loop_test SOURCES estimator_loop_test.cpp DEPS hil_estimator_loop LABELS estimator UNIT)
hil_add_test(estimator_options_test SOURCES estimator_options_test.cpp DEPS hil_estimator_options LABELS estimator UNIT)
