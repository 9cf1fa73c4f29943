# One convention for the whole tree: tests/<component>/<file>_test.cpp, one GoogleTest executable per file,
# registered with ctest by hil_add_test; multi-process tests start the real executables from build/bin.
add_subdirectory(idl)
add_subdirectory(model)
