# Every device backend against the CPU reference (backend_conformance_test.cpp):
# end to end on tiny, bundled, shared and generated meshes, stage by stage
# in each form a backend has, device listing and bad-device errors; one
# ctest entry per test and backend, labelled `opencl` or `vulkan`
# (qc_add_backend_test, tests/CMakeLists.txt). Not built for the sanitizer
# run, which runs no device backend. The binary asks for PoCL's basic device
# before main, as the tool does.
qc_add_backend_test(test_conformance BACKENDS opencl vulkan SOURCES backend_conformance_test.cpp)

# 10M triangles on Vulkan with the validation layer: minutes, so `slow`
# (the discovered case skips without QUADCELL_SLOW=1).
if(TARGET test_conformance AND qc_have_vulkan AND NOT QUADCELL_SANITIZE)
  foreach(t Backends/Agreement.Generated10M/vulkan)
    add_test(NAME ${t}.slow COMMAND test_conformance --gtest_filter=${t})
    set_tests_properties(${t}.slow PROPERTIES LABELS "vulkan;slow" ENVIRONMENT "QUADCELL_SLOW=1")
  endforeach()
endif()
