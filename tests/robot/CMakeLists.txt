t2a_add_test(t2a_tests_robot test_safety.cpp test_executor.cpp)
