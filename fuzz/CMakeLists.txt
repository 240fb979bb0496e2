# libFuzzer targets over the parsers of untrusted files. Needs clang (CXX=clang++).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TRACK2ACT_BUILD_FUZZERS needs clang: configure with CXX=clang++")
endif()

function(t2a_add_fuzzer name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act)
  target_compile_options(${name} PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

t2a_add_fuzzer(t2a_fuzz_safetensors fuzz_safetensors.cpp)
t2a_add_fuzzer(t2a_fuzz_tracks_json fuzz_tracks_json.cpp)
t2a_add_fuzzer(t2a_fuzz_image fuzz_image.cpp stb_image_instrumented.cpp)
t2a_add_fuzzer(t2a_fuzz_image16 fuzz_image16.cpp stb_image_instrumented.cpp)
t2a_add_fuzzer(t2a_fuzz_points fuzz_points.cpp)
t2a_add_fuzzer(t2a_fuzz_task fuzz_task.cpp)
target_include_directories(t2a_fuzz_task PRIVATE ${PROJECT_SOURCE_DIR}/examples/sim)  # task_spec.hpp: no MuJoCo
