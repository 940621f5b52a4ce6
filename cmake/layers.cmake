# qc_layer(TARGET ROOT name DIR folder [INTERFACE] [SOURCES ...]
#          [PUBLIC deps...] [PRIVATE deps...])
#
# One layer of host/ as one library. Its headers are reached as
# "ROOT/file.h" through an include root of its own: a folder in the build
# tree holding one link, ROOT -> host/DIR. A target sees a layer's headers
# only when it links that layer, so an include across layers that the
# dependencies do not allow fails to build (the including file's own folder
# is searched first, so a layer's sources can also name their own headers).
function(qc_layer target)
  cmake_parse_arguments(L "INTERFACE" "ROOT;DIR" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(root ${PROJECT_BINARY_DIR}/layers/${target})
  file(MAKE_DIRECTORY ${root})
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/host/${L_DIR} ${root}/${L_ROOT} SYMBOLIC)
  if(L_INTERFACE)
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE ${root})
    target_link_libraries(${target} INTERFACE ${L_PUBLIC})
  else()
    add_library(${target} STATIC ${L_SOURCES})
    target_include_directories(${target} PUBLIC ${root})
    target_link_libraries(${target} PUBLIC ${L_PUBLIC} PRIVATE ${L_PRIVATE})
  endif()
endfunction()
