# Mesh file I/O: readers, writers, the bad-file corpus (label io).
qc_add_test(test_io LABELS io SOURCES io_test.cpp)
# The test compresses fixtures at run time.
target_link_libraries(test_io PRIVATE ZLIB::ZLIB BZip2::BZip2)

# Hostile header counts against memory (io_limits_test.cpp): the tool under
# `ulimit -v`, and operator new counted in the test process. Release build
# only, and labelled cpu: AddressSanitizer cannot start under a lowered
# ulimit -v and brings its own operator new, so this must not be an `asan`
# test (qc_add_test labels every sanitizer-build test so).
if(NOT QUADCELL_SANITIZE)
  qc_add_test(test_io_limits LABELS cpu SOURCES io_limits_test.cpp)
  target_link_libraries(test_io_limits PRIVATE BZip2::BZip2)
endif()
