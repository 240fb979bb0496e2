# A project that uses an installed track2act: find_package(track2act CONFIG) + track2act::track2act.
cmake_minimum_required(VERSION 3.25)
project(track2act_consumer LANGUAGES CXX)
find_package(track2act 0.1 CONFIG REQUIRED)
add_executable(consumer ../cmake_consumer_main.cpp)
target_link_libraries(consumer PRIVATE track2act::track2act)
