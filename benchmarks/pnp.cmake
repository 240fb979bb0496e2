# Robust PnP (issues 4, 43): this library against an oracle and, when found, PoseLib (tools/build-poselib.sh, then
# -DCMAKE_PREFIX_PATH=its prefix) and OpenCV's solvePnPRansac.
t2a_add_benchmark(bench_pnp ${CMAKE_CURRENT_LIST_DIR}/bench_pnp.cpp)
find_package(PoseLib QUIET)
if(PoseLib_FOUND)
  message(STATUS "bench_pnp: PoseLib ${PoseLib_VERSION} found, its rows are on")
  target_compile_definitions(bench_pnp PRIVATE T2A_HAVE_POSELIB=1)
  target_link_libraries(bench_pnp PRIVATE PoseLib::PoseLib)
endif()
if(OpenCV_FOUND)
  target_compile_definitions(bench_pnp PRIVATE T2A_HAVE_OPENCV=1)
  target_link_libraries(bench_pnp PRIVATE ${OpenCV_LIBS})
  target_include_directories(bench_pnp SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12's AVX-512 false positive (docs/design.md §8) also comes as a definite -Wuninitialized from Eigen's predux.
  target_compile_options(bench_pnp PRIVATE -Wno-uninitialized)
endif()
