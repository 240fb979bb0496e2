t2a_add_test(t2a_tests_core test_error.cpp test_tool_frame.cpp test_tracks.cpp)
