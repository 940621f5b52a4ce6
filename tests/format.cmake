# The C, C++ and OpenCL C sources' formatting (scripts/check_format.sh, with
# the project's .clang-format). Release build only: it is the same check in
# every build, so it runs once.
if(NOT QUADCELL_SANITIZE)
  add_test(NAME check_format COMMAND ${PROJECT_SOURCE_DIR}/scripts/check_format.sh)
  set_tests_properties(check_format PROPERTIES LABELS format)
endif()
