# Unit tests: one GoogleTest executable per library folder, registered with CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

# t2a_add_test(NAME SOURCES...): a test executable linked to the library and GoogleTest.
# Tests find committed reference files through T2A_TEST_DATA_DIR.
function(t2a_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act track2act_dev_flags GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE T2A_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

foreach(folder core io geometry geometry_heavy motion nn diffusion predict policy robot examples)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/CMakeLists.txt")
    add_subdirectory(${folder})
  endif()
endforeach()
