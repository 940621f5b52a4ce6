# libFuzzer targets, one per reader, each a ctest test labelled `fuzz` that
# fuzzes for 15 s from a seed corpus copied out of tests/data. Included from
# the top level when QUADCELL_FUZZ=ON (clang; ./run also turns on ASan+UBSan).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "QUADCELL_FUZZ=ON needs clang: CC=clang CXX=clang++")
endif()

# The readers alone, built again with coverage instrumentation so libFuzzer
# can steer; quadcell_lib itself stays as the tests use it. The glob takes in
# the per-format parsers (ply_reader.cpp, obj_parser.cpp, stl_parser.cpp),
# which the in-core readers and the streams below share.
file(GLOB QC_FUZZ_IO_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/host/io/*.cpp)
# The writers write through core's OutputFile.
add_library(quadcell_io_fuzz STATIC ${QC_FUZZ_IO_SOURCES} ${PROJECT_SOURCE_DIR}/host/core/output_file.cpp)
target_include_directories(quadcell_io_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/host/include ${PROJECT_SOURCE_DIR}/host)
target_compile_options(quadcell_io_fuzz PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(quadcell_io_fuzz PRIVATE ZLIB::ZLIB BZip2::BZip2 TinyGLTF::TinyGLTF)

set(QC_FUZZ_TIME 15 CACHE STRING "Seconds each fuzz test runs under ctest")
# Memory: every run is held to -rss_limit_mb=256 -malloc_limit_mb=256, so
# an allocation sized by a hostile header count (rather than by the bytes
# that came) fails the test with the input that made it. AddressSanitizer
# keeps freed memory in a quarantine of 256 MB by default, which alone
# would pass the RSS limit after a few seconds: it is held to 16 MB here
# (recent frees are still caught).
set(QC_FUZZ_ENV "ASAN_OPTIONS=quarantine_size_mb=16")
set(QC_FUZZ_SEEDS ${PROJECT_SOURCE_DIR}/tests/data)

# target suffix | MeshFormat enumerator | seed file patterns (comma separated)
set(QC_FUZZ_TARGETS
  "ply|kPly|*.ply"
  "obj|kObj|*.obj"
  "off|kOff|*.off"
  "stl|kStl|*.stl"
  "gltf|kGltf|*.glb,*.gltf")

foreach(spec ${QC_FUZZ_TARGETS})
  string(REPLACE "|" ";" parts "${spec}")
  list(GET parts 0 fmt)
  list(GET parts 1 enumerator)
  list(GET parts 2 patterns)
  set(name fuzz_${fmt})
  add_executable(${name} fuzz_reader.cpp)
  target_compile_definitions(${name} PRIVATE QC_FUZZ_FORMAT=${enumerator})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE quadcell_io_fuzz)

  # Seeds: the good fixtures and the bad corpus of this format, copied at
  # configure time; libFuzzer adds what it finds to corpus/<fmt>, which
  # stays under the build tree.
  set(seed_dir ${CMAKE_CURRENT_BINARY_DIR}/seeds/${fmt})
  set(work_dir ${CMAKE_CURRENT_BINARY_DIR}/corpus/${fmt})
  file(MAKE_DIRECTORY ${seed_dir} ${work_dir} ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
  string(REPLACE "," ";" pattern_list "${patterns}")
  foreach(p ${pattern_list})
    file(GLOB seeds CONFIGURE_DEPENDS ${QC_FUZZ_SEEDS}/${p} ${QC_FUZZ_SEEDS}/bad/${p})
    # The small bundled meshes too.
    file(GLOB bundled ${PROJECT_SOURCE_DIR}/data/${p})
    foreach(b ${bundled})
      file(SIZE ${b} bytes)
      if(bytes LESS 65536)
        list(APPEND seeds ${b})
      endif()
    endforeach()
    if(seeds)
      file(COPY ${seeds} DESTINATION ${seed_dir})
    endif()
  endforeach()

  add_test(NAME ${name}
           COMMAND ${name} -max_total_time=${QC_FUZZ_TIME} -rss_limit_mb=256 -malloc_limit_mb=256 -timeout=10 -print_final_stats=1
                   -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}- ${work_dir} ${seed_dir})
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 300 ENVIRONMENT "${QC_FUZZ_ENV}")
endforeach()

# The streaming readers (host/stream) on the same seeds: each input is
# written to a file and streamed in small chunks, twice, and compared with
# the in-core reader (fuzz_stream.cpp). The stream's sources are built
# instrumented too, over the instrumented readers.
add_library(quadcell_stream_fuzz STATIC ${PROJECT_SOURCE_DIR}/host/stream/triangle_stream.cpp
                                        ${PROJECT_SOURCE_DIR}/host/core/parallel.cpp)
target_include_directories(quadcell_stream_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/host/include ${PROJECT_SOURCE_DIR}/host)
target_compile_options(quadcell_stream_fuzz PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(quadcell_stream_fuzz PUBLIC quadcell_io_fuzz Threads::Threads)

foreach(fmt ply obj stl)
  set(name fuzz_stream_${fmt})
  add_executable(${name} fuzz_stream.cpp)
  target_compile_definitions(${name} PRIVATE QC_FUZZ_EXT="${fmt}")
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE quadcell_stream_fuzz)
  set(work_dir ${CMAKE_CURRENT_BINARY_DIR}/corpus/stream_${fmt})
  file(MAKE_DIRECTORY ${work_dir})
  add_test(NAME ${name}
           COMMAND ${name} -max_total_time=${QC_FUZZ_TIME} -rss_limit_mb=256 -malloc_limit_mb=256 -timeout=10 -print_final_stats=1
                   -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}- ${work_dir}
                   ${CMAKE_CURRENT_BINARY_DIR}/seeds/${fmt})
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 300 ENVIRONMENT "${QC_FUZZ_ENV}")
endforeach()
