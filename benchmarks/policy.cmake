# The residual policy's control step at the paper's size (benchmarks/compare_policy.py: next to PyTorch).
t2a_add_benchmark(bench_policy ${CMAKE_CURRENT_LIST_DIR}/bench_policy.cpp)
