# The device backends' on-disk caches (caches_test.cpp): the entry envelope
# (backends/cache_entry.h) on its own, with label `cpu`.
qc_add_backend_test(test_caches BACKENDS cpu SOURCES caches_test.cpp)
if(TARGET test_caches)
  target_link_libraries(test_caches PRIVATE ZLIB::ZLIB)
endif()
