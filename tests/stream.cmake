# Out-of-core streaming (host/stream): streamed equals in-core on every
# format, chunk size and backend; mid-stream errors; standard input (label
# stream). test_stream_slow streams a generated 20M-triangle file and checks
# its peak memory (label slow, left out of ./run test by -LE slow; not built
# for the sanitizer run, where it would take many minutes).
qc_add_test(test_stream LABELS stream SOURCES stream_test.cpp)
target_link_libraries(test_stream PRIVATE ZLIB::ZLIB BZip2::BZip2)
if(QUADCELL_SANITIZE)
  target_compile_definitions(test_stream PRIVATE QC_TEST_CPU_ONLY)  # the CPU backend only under ASan
endif()
if(NOT QUADCELL_SANITIZE)
  qc_add_test(test_stream_slow LABELS slow SOURCES stream_test.cpp)
  target_link_libraries(test_stream_slow PRIVATE ZLIB::ZLIB BZip2::BZip2)
  target_compile_definitions(test_stream_slow PRIVATE QC_STREAM_SLOW)
endif()
