# Geometry that needs Ceres or CGAL (kept apart from the Eigen-only geometry tests).
t2a_add_test(t2a_tests_geometry_heavy test_point_cloud.cpp test_smoothing.cpp test_se3_manifold.cpp)
target_link_libraries(t2a_tests_geometry_heavy PRIVATE GTest::gmock)  # ceres/manifold_test_utils.h uses gmock
