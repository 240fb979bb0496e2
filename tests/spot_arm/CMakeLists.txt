# Spot's arm kinematics (examples/spot/spot_arm_kinematics.hpp) and t2a-spot's pose flags (pose_flag.hpp): Eigen
# only, so they are tested without the Spot SDK.
t2a_add_test(t2a_tests_spot_arm test_spot_arm_kinematics.cpp test_pose_flag.cpp)
target_include_directories(t2a_tests_spot_arm PRIVATE ${PROJECT_SOURCE_DIR}/examples/spot)
