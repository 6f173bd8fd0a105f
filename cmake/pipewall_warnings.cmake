add_library(pipewall_warnings INTERFACE)
target_compile_options(pipewall_warnings INTERFACE -Wall -Wextra -Wno-unused-parameter)
if(PIPEWALL_WERROR AND PROJECT_IS_TOP_LEVEL)
    target_compile_options(pipewall_warnings INTERFACE -Werror)
endif()
# PIPEWALL_SANITIZE: ON (= address,undefined) or thread. Every target of the project links this
# interface, so the whole build is instrumented alike.
if(PIPEWALL_SANITIZE)
    if(PIPEWALL_SANITIZE STREQUAL "thread")
        set(_sanitizers thread)
    else()
        set(_sanitizers address,undefined)
    endif()
    target_compile_options(pipewall_warnings INTERFACE -fsanitize=${_sanitizers} -fno-omit-frame-pointer)
    target_link_options(pipewall_warnings INTERFACE -fsanitize=${_sanitizers})
    # Under ASan Eigen stops trusting malloc's alignment while Debian's PCL allocates with plain
    # malloc: every PointCloud crossing the boundary would read as a bad free (DESIGN.md §4).
    target_compile_definitions(pipewall_warnings INTERFACE EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
# libFuzzer's coverage instrumentation for the code the fuzz targets reach (fuzz/).
if(PIPEWALL_BUILD_FUZZERS)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
        message(FATAL_ERROR "PIPEWALL_BUILD_FUZZERS needs clang (libFuzzer), got ${CMAKE_CXX_COMPILER_ID}")
    endif()
    target_compile_options(pipewall_warnings INTERFACE -fsanitize=fuzzer-no-link)
endif()
