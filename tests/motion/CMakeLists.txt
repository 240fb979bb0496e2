# From tracks to motion: depth back-projection, Algorithm 1, smoothing, resampling, the open-loop plan.
t2a_add_test(t2a_tests_motion test_depth.cpp test_rigid_transforms.cpp test_open_loop_plan.cpp)
