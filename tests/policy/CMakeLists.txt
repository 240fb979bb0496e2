# Residual actions (composition, plan tokens) and the residual policy network (parity with
# tools/t2a_reference_policy.py through tests/data/policy, written by tools/make_policy_reference.py).
t2a_add_test(t2a_tests_policy test_residual.cpp test_residual_policy.cpp test_policy_point_features.cpp)
