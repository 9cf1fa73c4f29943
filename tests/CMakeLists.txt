# One convention for the whole tree: tests/<component>/<file>_test.cpp, one GoogleTest executable per file,
# registered with ctest by hil_add_test; multi-process tests start the real executables from build/bin.
add_subdirectory(idl)
add_subdirectory(model)
add_subdirectory(plant_sim)
add_subdirectory(estimator)
add_subdirectory(mpc)
add_subdirectory(actuator_gw)
add_subdirectory(deploy)
add_subdirectory(integration)
add_subdirectory(fuzz)
add_subdirectory(security)
add_subdirectory(scenarios)
add_subdirectory(layering)
