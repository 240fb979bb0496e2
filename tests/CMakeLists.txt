# Unit tests: one GoogleTest executable per library folder, registered with CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

# t2a_add_test(NAME SOURCES...): a test executable linked to the library and GoogleTest.
# Tests find committed reference files through T2A_TEST_DATA_DIR.
function(t2a_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act track2act_dev_flags GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE T2A_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
                                             T2A_FUZZ_CORPUS_DIR="${PROJECT_SOURCE_DIR}/fuzz/corpus")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

# The simulated-robot tests (tests/examples: MuJoCo, the whole pipeline) can be left out, as CI's sanitizer build
# does: they compile everything at once, and the library code they run has its own unit tests.
option(TRACK2ACT_TEST_SIM "Build and run the simulated-robot and pipeline tests (tests/examples)" ON)
set(t2a_test_folders core io geometry geometry_heavy motion nn diffusion predict policy robot pipeline tools sim_tasks)
if(TRACK2ACT_TEST_SIM AND TRACK2ACT_BUILD_SIM)
  list(APPEND t2a_test_folders examples)
endif()
foreach(folder ${t2a_test_folders})
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/CMakeLists.txt")
    add_subdirectory(${folder})
  endif()
endforeach()
