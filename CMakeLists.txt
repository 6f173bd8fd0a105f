cmake_minimum_required(VERSION 3.21)
project(pipewall VERSION 0.1.0 LANGUAGES C CXX)

if(NOT DEFINED CMAKE_CXX_STANDARD)
    set(CMAKE_CXX_STANDARD 17)
    set(CMAKE_CXX_STANDARD_REQUIRED ON)
endif()
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PIPEWALL_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(PIPEWALL_BUILD_BENCHMARKS "Build the Google Benchmark suite" OFF)
option(PIPEWALL_WERROR "Treat warnings as errors" OFF)
set(PIPEWALL_SANITIZE OFF CACHE STRING "Sanitizers: ON (AddressSanitizer + UBSan), thread, or OFF")
option(PIPEWALL_BUILD_FUZZERS "Build the libFuzzer targets (clang)" OFF)
# A live Kinect v1 source for `stream send --source kinect` (Debian libfreenect-dev); its tests
# play a recording through libfreenect's own fakenect library.
option(PIPEWALL_WITH_FREENECT "Build the Kinect v1 depth source (libfreenect)" OFF)

# Every dependency comes from a Debian 12 -dev package; nothing is downloaded.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common filters octree kdtree search io)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(pipewall_warnings)
include(pipewall_module)

configure_file(include/pipewall/version.h.in ${PROJECT_BINARY_DIR}/include/pipewall/version.h @ONLY)

add_subdirectory(src)
add_subdirectory(cli)

if(PIPEWALL_BUILD_TESTS)
    enable_testing()
    find_package(GTest REQUIRED)
    include(GoogleTest)
    add_subdirectory(tests)
endif()

if(PIPEWALL_BUILD_FUZZERS)
    add_subdirectory(fuzz)
endif()

if(PIPEWALL_BUILD_BENCHMARKS)
    find_package(benchmark REQUIRED)
    add_subdirectory(benchmarks)
endif()
