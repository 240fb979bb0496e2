# Unit tests: one GoogleTest executable per library folder, registered with CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

# One unity source per test executable (CMake's UNITY_BUILD): a header-only library instantiates the same Eigen,
# Ceres and kernel templates in every test file that uses them, and compiling a folder's files as one translation
# unit does that once. So the files of one executable must not define the same helper names, and a fixture from
# an anonymous namespace has its tests in that namespace too (g++'s -Wsubobject-linkage in an included file).
option(TRACK2ACT_UNITY_TESTS "Compile each test executable as one unity translation unit" ON)

# t2a_add_test(NAME SOURCES...): a test executable linked to the library and GoogleTest.
# Tests find committed reference files through T2A_TEST_DATA_DIR.
function(t2a_add_test name)
  add_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES UNITY_BUILD ${TRACK2ACT_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 0)
  target_link_libraries(${name} PRIVATE track2act::track2act track2act_dev_flags GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE T2A_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
                                             T2A_FUZZ_CORPUS_DIR="${PROJECT_SOURCE_DIR}/fuzz/corpus")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

# The simulated-robot tests (tests/examples: MuJoCo, the whole pipeline) can be left out: they compile the planner
# twice more, and the library code they run has its own unit tests.
option(TRACK2ACT_TEST_SIM "Build and run the simulated-robot and pipeline tests (tests/examples)" ON)
set(t2a_test_folders core io geometry geometry_heavy motion nn diffusion predict policy robot pipeline tools sim_tasks
                     spot_arm)
if(TRACK2ACT_TEST_SIM AND TRACK2ACT_BUILD_SIM)
  list(APPEND t2a_test_folders examples)
endif()
foreach(folder ${t2a_test_folders})
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/CMakeLists.txt")
    add_subdirectory(${folder})
  endif()
endforeach()
