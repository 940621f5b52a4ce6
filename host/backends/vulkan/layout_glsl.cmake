# Generates a GLSL copy of a C layout header (host/core/layout.h, and
# host/backends/vulkan/vk_push.h written in the same subset), so the shaders and the
# C++ host share one source of truth. Script mode:
#   cmake -DQC_IN=layout.h -DQC_OUT=layout.glsl -P layout_glsl.cmake
#
# The C subset it understands, line by line (the headers keep to it):
#  - `#ifdef __OPENCL_VERSION__ ... #endif` type blocks and `#include` lines:
#    dropped (GLSL gets qc_* types as macros below);
#  - `#define` lines: kept, with the C `ull` / `u` integer suffixes made GLSL
#    (`ul` for 64-bit, `u` stays) and a bare C double literal (`1e-3`, the
#    whole value) given GLSL's double suffix (`1e-3lf`);
#  - `enum { A = 0, B, C };` (one or more lines): `const int A = 0; ...`;
#  - `typedef struct Name {` ... `} Name;`: `struct Name {` ... `};`;
#  - everything else (fields, comments, guards) verbatim.
# glslang then rejects anything outside the subset, failing the build.

if(NOT CMAKE_SCRIPT_MODE_FILE)
  message(FATAL_ERROR "layout_glsl.cmake is a script: cmake -P")
endif()

file(READ "${QC_IN}" text)
get_filename_component(in_name "${QC_IN}" NAME)
# Split into lines, keeping empty ones; protect ';' (CMake's list separator).
string(REPLACE ";" "<QC_SEMI>" text "${text}")
string(REPLACE "\n" ";" lines "${text}")

set(out "// Generated from ${in_name} by host/backends/vulkan/layout_glsl.cmake. Do not edit.\n")
string(APPEND out "// qc_* scalar types of the C header, as GLSL types.\n")
string(APPEND out "#define qc_i64 int64_t\n#define qc_u64 uint64_t\n#define qc_u32 uint\n")

set(skip_depth 0)     # inside #ifdef __OPENCL_VERSION__ (counting nested #if)
set(in_enum OFF)
set(enum_text "")
foreach(line IN LISTS lines)
  string(REPLACE "<QC_SEMI>" ";" line "${line}")
  string(STRIP "${line}" s)
  if(skip_depth GREATER 0)
    if(s MATCHES "^#[ \t]*if")
      math(EXPR skip_depth "${skip_depth} + 1")
    elseif(s MATCHES "^#[ \t]*endif")
      math(EXPR skip_depth "${skip_depth} - 1")
    endif()
    continue()
  endif()
  if(s MATCHES "^#[ \t]*ifdef[ \t]+__OPENCL_VERSION__")
    set(skip_depth 1)
    continue()
  endif()
  if(s MATCHES "^#[ \t]*include")
    continue()
  endif()
  if(in_enum OR s MATCHES "^enum[ \t]*{")
    set(in_enum ON)
    string(APPEND enum_text " ${s}")
    if(s MATCHES "}")
      # enum { A = 0, B, C }; -> const int A = 0; const int B = 1; ...
      string(REGEX REPLACE "^.*{(.*)}.*$" "\\1" body "${enum_text}")
      string(REPLACE "," ";" items "${body}")
      set(value 0)
      foreach(item IN LISTS items)
        string(STRIP "${item}" item)
        if(item STREQUAL "")
          continue()
        endif()
        if(item MATCHES "^([A-Za-z_][A-Za-z0-9_]*)[ \t]*=[ \t]*([0-9]+)$")
          set(name "${CMAKE_MATCH_1}")
          set(value "${CMAKE_MATCH_2}")
        elseif(item MATCHES "^([A-Za-z_][A-Za-z0-9_]*)$")
          set(name "${CMAKE_MATCH_1}")
        else()
          message(FATAL_ERROR "${in_name}: enum item '${item}' is outside the GLSL subset")
        endif()
        string(APPEND out "const int ${name} = ${value};\n")
        math(EXPR value "${value} + 1")
      endforeach()
      set(in_enum OFF)
      set(enum_text "")
    endif()
    continue()
  endif()
  if(s MATCHES "^typedef[ \t]+struct[ \t]+([A-Za-z_][A-Za-z0-9_]*)[ \t]*{(.*)$")
    string(APPEND out "struct ${CMAKE_MATCH_1} {${CMAKE_MATCH_2}\n")
    continue()
  endif()
  if(s MATCHES "^}[ \t]*([A-Za-z_][A-Za-z0-9_]*)[ \t]*;(.*)$")
    string(APPEND out "};${CMAKE_MATCH_2}\n")
    continue()
  endif()
  if(s MATCHES "^#[ \t]*define")
    # 64-bit literals: C ull/ULL -> GLSL ul.
    string(REGEX REPLACE "([0-9a-fA-FxX]+)[uU][lL][lL]" "\\1ul" line "${line}")
    # A C floating literal without suffix is a double; GLSL's is a float:
    # a whole-value decimal literal with a point or an exponent gets `lf`.
    if(line MATCHES "^([ \t]*#[ \t]*define[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]+)([0-9]+\\.?[0-9]*([eE][-+]?[0-9]+)?)([ \t]*(/\\*.*)?)$")
      set(head "${CMAKE_MATCH_1}")
      set(value "${CMAKE_MATCH_2}")
      set(tail "${CMAKE_MATCH_4}")
      if(value MATCHES "[.eE]")
        set(line "${head}${value}lf${tail}")
      endif()
    endif()
  endif()
  string(APPEND out "${line}\n")
endforeach()

file(WRITE "${QC_OUT}.tmp" "${out}")
file(COPY_FILE "${QC_OUT}.tmp" "${QC_OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${QC_OUT}.tmp")
