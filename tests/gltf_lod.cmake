# glTF LOD output (MSFT_lod): read back with tinygltf and checked against the
# in-memory chain, through the API and the tool, and run through the Khronos
# glTF validator (label io).
qc_add_test(test_gltf_lod LABELS io SOURCES gltf_lod_test.cpp)
target_link_libraries(test_gltf_lod PRIVATE TinyGLTF::TinyGLTF)

# The validator is the npm package gltf-validator, which ./run installs under
# build/node; node runs it through tests/gltf_validate.mjs. Without either the
# validator tests skip and say why. The test looks in this build tree first,
# then in the release build's (the sanitizer build shares it).
find_program(QC_NODE_EXECUTABLE node)
set(qc_node "${QC_NODE_EXECUTABLE}")
if(NOT QC_NODE_EXECUTABLE)
  set(qc_node "")
endif()
set(qc_node_modules "${CMAKE_BINARY_DIR}/node/node_modules" "${PROJECT_SOURCE_DIR}/build/node/node_modules")
list(REMOVE_DUPLICATES qc_node_modules)
string(JOIN ":" qc_node_modules ${qc_node_modules})
target_compile_definitions(test_gltf_lod PRIVATE
  QUADCELL_NODE="${qc_node}"
  QUADCELL_GLTF_VALIDATE_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/gltf_validate.mjs"
  QUADCELL_NODE_MODULES_DIRS="${qc_node_modules}")
