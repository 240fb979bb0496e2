# Schedules, respacing and the samplers against tests/data/diffusion (written by tools/make_sampler_reference.py),
# and step by step against the closed-form optimal denoiser of Gaussian data (test_sampler_gaussian.cpp).
t2a_add_test(t2a_tests_diffusion test_schedule.cpp test_samplers.cpp test_sampler_analytic.cpp
  test_sampler_gaussian.cpp)
