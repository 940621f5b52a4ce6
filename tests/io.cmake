# Mesh file I/O: readers, writers, the bad-file corpus (label io).
qc_add_test(test_io LABELS io SOURCES io_test.cpp)
# The test compresses fixtures at run time.
target_link_libraries(test_io PRIVATE ZLIB::ZLIB BZip2::BZip2)
