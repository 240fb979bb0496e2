# Compiles every public header alone as C++17, to prove that each includes what it uses, and all of them
# together as C++20, to prove they build in that standard too (one translation unit: the header stage of CI
# stays short).
# The per-stage and umbrella headers (track2act/*.hpp) only include headers of the stage folders, each compiled
# alone here; they are compiled together with everything in the C++20 unit (alone they would repeat whole stages).
file(GLOB_RECURSE t2a_public_headers RELATIVE "${PROJECT_SOURCE_DIR}/include"
     CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/include/track2act/*/*.hpp")
file(GLOB t2a_umbrella_headers RELATIVE "${PROJECT_SOURCE_DIR}/include"
     CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/include/track2act/*.hpp")
set(sources "")
set(all_includes "")
foreach(header ${t2a_public_headers})
  string(MAKE_C_IDENTIFIER "${header}" stem)
  set(source "${CMAKE_CURRENT_BINARY_DIR}/cxx17/${stem}.cpp")
  file(CONFIGURE OUTPUT "${source}" CONTENT "#include <${header}>\n")
  list(APPEND sources "${source}")
  string(APPEND all_includes "#include <${header}>\n")
endforeach()
foreach(header ${t2a_umbrella_headers})
  string(APPEND all_includes "#include <${header}>\n")
endforeach()
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/cxx20/all_headers.cpp" CONTENT "${all_includes}")

add_library(t2a_header_check_cxx17 OBJECT ${sources})
add_library(t2a_header_check_cxx20 OBJECT "${CMAKE_CURRENT_BINARY_DIR}/cxx20/all_headers.cpp")
foreach(standard 17 20)
  target_link_libraries(t2a_header_check_cxx${standard} PRIVATE track2act::track2act track2act_dev_flags)
  # Parse and check only: the point is that the headers compile, not their code generation.
  target_compile_options(t2a_header_check_cxx${standard} PRIVATE -fsyntax-only)
  set_target_properties(t2a_header_check_cxx${standard} PROPERTIES
    CXX_STANDARD ${standard} CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
endforeach()
