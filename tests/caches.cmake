# The device backends' on-disk caches (caches_test.cpp): the entry envelope
# (backends/cache_entry.h) on its own, with label `cpu`; and, per device
# backend with its label, damaged entries met by fresh runs of the tool, each
# test with a cache folder of its own (not the build tree's).
qc_add_backend_test(test_caches BACKENDS cpu opencl vulkan SOURCES caches_test.cpp)
if(TARGET test_caches)
  target_link_libraries(test_caches PRIVATE ZLIB::ZLIB)
endif()
