# The whole pipeline in one call (pipeline::run_pipeline) over a scripted robot and track source: no MuJoCo; the
# planner (plan_from_tracks) against known box motions on a table.
t2a_add_test(t2a_tests_run_pipeline test_run_pipeline.cpp test_grasp_centre.cpp test_planner_motion.cpp)
