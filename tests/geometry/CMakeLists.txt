t2a_add_test(t2a_tests_geometry
  test_se3.cpp
  test_camera.cpp
  test_p3p.cpp
  test_pnp_linear.cpp
  test_ransac.cpp
  test_pnp_refine.cpp
  test_pnp.cpp
  test_allocations.cpp
  test_planar_motion.cpp
  test_support_plane.cpp)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # The GCC 12 AVX-512 false positive of docs/design.md §8 also comes as a definite -Wuninitialized
  # (_mm512_extractf64x4_pd inside Eigen's predux, reached from 4x4 norms in these tests).
  target_compile_options(t2a_tests_geometry PRIVATE -Wno-uninitialized)
endif()
