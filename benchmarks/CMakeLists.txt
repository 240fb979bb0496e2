# Microbenchmarks (Google Benchmark). Peers (OpenCV) are optional and only used here.
find_package(benchmark REQUIRED)
find_package(OpenCV QUIET COMPONENTS core calib3d)

# t2a_add_benchmark(NAME SOURCES...): a Google Benchmark executable linked to the library.
function(t2a_add_benchmark name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act track2act_dev_flags benchmark::benchmark)
endfunction()

# One .cmake file per topic, so that topics can be added without editing this file.
file(GLOB t2a_benchmark_topics CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cmake")
foreach(topic ${t2a_benchmark_topics})
  include(${topic})
endforeach()
