# The tool under too little memory, a full disk and oversized values. The
# release build only: AddressSanitizer cannot start under a lowered
# ulimit -v, and its shadow memory makes the memory limits meaningless.
if(NOT QUADCELL_SANITIZE)
  qc_add_test(test_resource_limits LABELS cpu SOURCES resource_limits_test.cpp)
endif()
