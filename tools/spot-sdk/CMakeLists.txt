# Builds the parts of the Boston Dynamics Spot C++ SDK that t2a-spot and the Spot emulator need, from an unmodified
# checkout given as SPOT_SDK_DIR, with Debian 12's Protobuf, gRPC, Eigen and CLI11 (tools/build-spot-sdk.sh drives
# it). Nothing of the SDK is copied here: sources and protos are read from the checkout, outputs go to the build and
# install folders.
#
# By default only what the project's Spot code links is compiled: 43 of the 152 protos (55 generated sources: the
# .grpc.pb.cc only of the 12 with a service, as in the full build) and 57 of the 136 client sources: 195 s on 2 quiet
# cores. -DBOSDYN_BUILD_ALL=ON (build-spot-sdk.sh --all) compiles every proto and every client
# source, as the SDK's own build does. All of the SDK's headers and protos are installed either way, so by default
# the headers of the clients that are not compiled are installed too; they include .pb.h files that only the full
# build generates.
#
# Why not the SDK's own cpp/CMakeLists.txt: it needs a Protobuf CMake config (Debian ships none, and CMake 3.25's
# FindProtobuf protobuf_generate names outputs relative to the calling folder, not to IMPORT_DIRS), it copies the
# protos into the checkout, and it compiles every client source twice (shared and static) plus its examples.
# This project compiles each source once and installs the same package the SDK does: CMake package `bosdyn` with
# the targets bosdyn::bosdyn_api and bosdyn::bosdyn_client (shared), headers under include/.
cmake_minimum_required(VERSION 3.16)
project(bosdyn_for_track2act LANGUAGES CXX)

set(SPOT_SDK_DIR "" CACHE PATH "An unmodified checkout of boston-dynamics/spot-cpp-sdk (the folder with cpp/ and protos/)")
if(NOT EXISTS "${SPOT_SDK_DIR}/cpp/CMakeLists.txt" OR NOT EXISTS "${SPOT_SDK_DIR}/protos/bosdyn/api")
  message(FATAL_ERROR "SPOT_SDK_DIR='${SPOT_SDK_DIR}' is not a spot-cpp-sdk checkout (no cpp/CMakeLists.txt or "
                      "protos/bosdyn/api there)")
endif()
file(STRINGS "${SPOT_SDK_DIR}/cpp/CMakeLists.txt" sdk_project_line REGEX "^project *\\(bosdyn VERSION")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" SDK_VERSION "${sdk_project_line}")
if(NOT SDK_VERSION)
  message(FATAL_ERROR "cannot read the SDK version from ${SPOT_SDK_DIR}/cpp/CMakeLists.txt")
endif()
message(STATUS "Spot C++ SDK ${SDK_VERSION} from ${SPOT_SDK_DIR}")

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)

find_package(Protobuf REQUIRED)  # Debian: FindProtobuf (module); no config
find_package(gRPC CONFIG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
get_target_property(grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)

option(BOSDYN_BUILD_ALL "Compile every proto and every client source of the SDK, not only what track2act uses" OFF)

# ---- bosdyn_api: protos generated relative to the import folder (upstream protobuf_generate's semantics), so that
# "bosdyn/api/x.proto" becomes <gen>/bosdyn/api/x.pb.{h,cc} as the SDK's includes expect.
set(proto_root "${SPOT_SDK_DIR}/protos")
set(gen_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
if(BOSDYN_BUILD_ALL)
  file(GLOB_RECURSE proto_files RELATIVE "${proto_root}" CONFIGURE_DEPENDS "${proto_root}/*.proto")
else()
  # The roots; everything they import, transitively, is generated too (a generated .pb.cc references its imports'
  # descriptors and its .pb.h includes theirs). Each service proto brings its messages.
  set(proto_roots
      # served by the emulator (examples/spot/emulator/spot_emulator.cpp) and used by the adapter through the client
      # of the same name (auth: Robot::Authenticate; directory: EnsureServiceClient resolves services there;
      # robot_id: the emulator's identity, and Robot reads it)
      bosdyn/api/auth_service.proto
      bosdyn/api/directory_service.proto
      bosdyn/api/robot_id_service.proto
      bosdyn/api/time_sync_service.proto
      bosdyn/api/lease_service.proto
      bosdyn/api/estop_service.proto
      bosdyn/api/power_service.proto
      bosdyn/api/robot_state_service.proto
      bosdyn/api/image_service.proto
      bosdyn/api/robot_command_service.proto
      # not used by the project, but client/robot/robot.cpp creates these clients (payload and service
      # registration), so bosdyn_client cannot link without them
      bosdyn/api/directory_registration_service.proto
      bosdyn/api/payload_registration_service.proto
      # included by client/robot_command/robot_command_builder.h (Spot's mobility parameters); imported by no
      # service
      bosdyn/api/spot/robot_command.proto
      # included by client/data_chunk/data_chunking.h, which client/service_client/service_client.h (every client)
      # includes
      bosdyn/api/data_chunk.proto)
  set(proto_files)
  set(proto_queue ${proto_roots})
  while(proto_queue)
    list(POP_FRONT proto_queue rel)
    if(rel IN_LIST proto_files)
      continue()
    endif()
    if(NOT EXISTS "${proto_root}/${rel}")
      if(rel MATCHES "^google/protobuf/")
        continue()  # Protobuf's own well-known types: in libprotobuf, headers from its package
      endif()
      message(FATAL_ERROR "${rel} (a root or an import of one) is not in ${proto_root}: after an SDK update, fix the "
                          "list proto_roots in ${CMAKE_CURRENT_LIST_FILE}, or configure with -DBOSDYN_BUILD_ALL=ON")
    endif()
    list(APPEND proto_files "${rel}")
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${proto_root}/${rel}")  # imports may change
    file(STRINGS "${proto_root}/${rel}" import_lines REGEX "^[ \t]*import[ \t]")
    foreach(line IN LISTS import_lines)
      if(line MATCHES "^[ \t]*import[ \t]+(public[ \t]+|weak[ \t]+)?\"([^\"]+)\"")
        list(APPEND proto_queue "${CMAKE_MATCH_2}")
      endif()
    endforeach()
  endwhile()
  list(SORT proto_files)
endif()
set(api_sources)
foreach(rel IN LISTS proto_files)
  string(REGEX REPLACE "\\.proto$" "" stem "${rel}")
  set(outs "${gen_dir}/${stem}.pb.cc" "${gen_dir}/${stem}.pb.h" "${gen_dir}/${stem}.grpc.pb.cc"
           "${gen_dir}/${stem}.grpc.pb.h")
  add_custom_command(
    OUTPUT ${outs}
    COMMAND ${CMAKE_COMMAND} -E make_directory "${gen_dir}"
    COMMAND protobuf::protoc -I "${proto_root}" --cpp_out "${gen_dir}" --grpc_out "${gen_dir}"
            "--plugin=protoc-gen-grpc=${grpc_cpp_plugin}" "${rel}"
    DEPENDS "${proto_root}/${rel}" protobuf::protoc
    WORKING_DIRECTORY "${proto_root}"
    COMMENT "protoc ${rel}"
    VERBATIM)
  list(APPEND api_sources "${gen_dir}/${stem}.pb.cc")
  # A .grpc.pb.cc of a proto without a service defines nothing but takes as long to compile as a small service's
  # (the gRPC headers): 100 of the 152 are such, about 18 of the full build's 81 minutes. Its .grpc.pb.h is
  # generated all the same.
  file(STRINGS "${proto_root}/${rel}" service_lines REGEX "^[ \t]*service[ \t]")
  if(service_lines)
    list(APPEND api_sources "${gen_dir}/${stem}.grpc.pb.cc")
  endif()
endforeach()

add_library(bosdyn_api SHARED ${api_sources})
target_include_directories(bosdyn_api PUBLIC $<BUILD_INTERFACE:${gen_dir}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bosdyn_api PUBLIC protobuf::libprotobuf gRPC::grpc++ Threads::Threads)
# Generated code: its warnings are not ours to fix.
target_compile_options(bosdyn_api PRIVATE -w)

# ---- bosdyn_client: each source once.
set(client_root "${SPOT_SDK_DIR}/cpp/bosdyn")
if(BOSDYN_BUILD_ALL)
  file(GLOB_RECURSE client_sources CONFIGURE_DEPENDS "${client_root}/*.cpp")
else()
  # What the project's Spot objects (spot_robot.hpp via t2a_spot_main.cpp, the emulator, its test) link, closed over
  # what those sources link in turn (nm on a full build of SDK 5.1.1). A folder stands for its *.cpp, where all of
  # them are needed; elsewhere the files are named. Each source includes only .pb.h files of proto_files (checked
  # for 5.1.1). After an SDK update, a missing source shows as an undefined symbol when bosdyn_client links
  # (--no-undefined below), a missing proto as a missing .pb.h when a source compiles.
  set(client_parts
      # ClientSdk, Robot (authentication, the directory, tokens, the channel) and what Robot creates
      client/sdk/client_sdk.cpp
      client/robot
      client/service_client
      client/auth
      client/directory/directory_client.cpp
      client/directory/directory_error_codes.cpp
      client/directory_registration/directory_registration_client.cpp
      client/directory_registration/directory_registration_error_codes.cpp
      client/payload_registration/payload_registration_client.cpp
      client/payload_registration/payload_registration_error_codes.cpp
      client/robot_id
      client/util/periodic_thread_helper.cpp  # token_manager's refresh thread
      client/processors/common_request_processor.cpp
      client/processors/common_response_processor.cpp
      client/processors/request_processor_chain.cpp
      client/processors/response_processor_chain.cpp
      client/data_chunk  # not linked by the project, but service_client.h declares it (data_chunking.h); small
      # the clients the adapter uses
      client/time_sync
      client/lease
      client/estop
      client/power
      client/robot_state/robot_state_client.cpp
      client/image
      client/robot_command/robot_command_builder.cpp
      client/robot_command/robot_command_client.cpp
      client/robot_command/robot_command_error_codes.cpp
      client/robot_command/robot_command_helpers.cpp
      # error codes, status, time and frame math they share
      client/error_codes/client_creation_error_code.cpp
      client/error_codes/error_type_condition.cpp
      client/error_codes/header_error_code.cpp
      client/error_codes/lease_wallet_error_code.cpp
      client/error_codes/rpc_error_code.cpp
      client/error_codes/sdk_error_code.cpp
      client/error_codes/time_sync_helper_error_code.cpp
      common/assert_precondition.cpp
      common/robot_time_converter.cpp
      common/status.cpp
      common/success_condition.cpp
      common/time.cpp
      math/api_common_frames.cpp
      math/frame_helpers.cpp
      math/proto_math.cpp)
  set(client_sources)
  foreach(part IN LISTS client_parts)
    if(IS_DIRECTORY "${client_root}/${part}")
      file(GLOB part_sources CONFIGURE_DEPENDS "${client_root}/${part}/*.cpp")
    elseif(EXISTS "${client_root}/${part}")
      set(part_sources "${client_root}/${part}")
    else()
      set(part_sources)
    endif()
    if(NOT part_sources)
      message(FATAL_ERROR "cpp/bosdyn/${part} is not in ${SPOT_SDK_DIR} (or has no .cpp): after an SDK update, fix the "
                          "list client_parts in ${CMAKE_CURRENT_LIST_FILE}, or configure with -DBOSDYN_BUILD_ALL=ON")
    endif()
    list(APPEND client_sources ${part_sources})
  endforeach()
  list(REMOVE_DUPLICATES client_sources)
endif()
list(LENGTH proto_files n_protos)
list(LENGTH client_sources n_client)
if(BOSDYN_BUILD_ALL)
  message(STATUS "bosdyn: all ${n_protos} protos and ${n_client} client sources (BOSDYN_BUILD_ALL)")
else()
  message(STATUS "bosdyn: ${n_protos} protos and ${n_client} client sources, what track2act uses "
                 "(-DBOSDYN_BUILD_ALL=ON for all)")
endif()
add_library(bosdyn_client SHARED ${client_sources})
target_include_directories(bosdyn_client PUBLIC $<BUILD_INTERFACE:${SPOT_SDK_DIR}/cpp>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bosdyn_client PUBLIC bosdyn_api Eigen3::Eigen)
target_compile_options(bosdyn_client PRIVATE -w)
# A source that a compiled one needs and that is left out fails the link here, not later when t2a-spot links.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND NOT APPLE)
  target_link_options(bosdyn_api PRIVATE "LINKER:--no-undefined")
  target_link_options(bosdyn_client PRIVATE "LINKER:--no-undefined")
endif()
set_target_properties(bosdyn_api bosdyn_client PROPERTIES VERSION ${SDK_VERSION} SOVERSION ${SDK_VERSION})

# ---- Install: libraries, the SDK's headers and the generated ones, and a `bosdyn` package.
install(TARGETS bosdyn_api bosdyn_client EXPORT bosdynTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY "${SPOT_SDK_DIR}/cpp/bosdyn" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.h" PATTERN "*.hpp")
install(DIRECTORY "${gen_dir}/" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(DIRECTORY "${proto_root}/" DESTINATION ${CMAKE_INSTALL_DATADIR}/bosdyn/protos FILES_MATCHING PATTERN "*.proto")
install(FILES "${SPOT_SDK_DIR}/LICENSE" DESTINATION ${CMAKE_INSTALL_DATADIR}/bosdyn)
set(config_dir ${CMAKE_INSTALL_LIBDIR}/cmake/bosdyn)
install(EXPORT bosdynTargets NAMESPACE bosdyn:: FILE bosdynTargets.cmake DESTINATION ${config_dir})
include(CMakePackageConfigHelpers)
configure_package_config_file(bosdynConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfig.cmake"
                              INSTALL_DESTINATION ${config_dir})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/bosdynConfigVersion.cmake" VERSION ${SDK_VERSION}
                                 COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfigVersion.cmake"
        DESTINATION ${config_dir})
