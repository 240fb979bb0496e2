# Compiles every public header alone, as C++17 and as C++20, to prove that each includes what it uses.
file(GLOB_RECURSE t2a_public_headers RELATIVE "${PROJECT_SOURCE_DIR}/include"
     CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/include/track2act/*.hpp")
foreach(standard 17 20)
  set(sources "")
  foreach(header ${t2a_public_headers})
    string(MAKE_C_IDENTIFIER "${header}" stem)
    set(source "${CMAKE_CURRENT_BINARY_DIR}/cxx${standard}/${stem}.cpp")
    file(CONFIGURE OUTPUT "${source}" CONTENT "#include <${header}>\n")
    list(APPEND sources "${source}")
  endforeach()
  add_library(t2a_header_check_cxx${standard} OBJECT ${sources})
  target_link_libraries(t2a_header_check_cxx${standard} PRIVATE track2act::track2act track2act_dev_flags)
  # Parse and check only: the point is that each header compiles alone, not its code generation.
  target_compile_options(t2a_header_check_cxx${standard} PRIVATE -fsyntax-only)
  set_target_properties(t2a_header_check_cxx${standard} PROPERTIES
    CXX_STANDARD ${standard} CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
endforeach()
