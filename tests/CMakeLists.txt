add_library(pipewall_test_support INTERFACE)
target_include_directories(pipewall_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(pipewall_test_support INTERFACE
    PIPEWALL_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/real"
    PIPEWALL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    PIPEWALL_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/samples")

add_subdirectory(map)
add_subdirectory(io)
add_subdirectory(filters)
add_subdirectory(synth)
add_subdirectory(measure)
add_subdirectory(octree)
add_subdirectory(recon)
add_subdirectory(plot)
add_subdirectory(pipeline)
add_subdirectory(sweep)
add_subdirectory(stream)

# Public headers must not leak third-party types (STYLE S1).
add_test(NAME PublicHeaders.NoThirdPartyIncludes
    COMMAND sh -c "! grep -rnE '^[[:space:]]*#[[:space:]]*include.*(pcl/|embree|OpenMesh|OpenImageIO|nlohmann|tbb/)' ${PROJECT_SOURCE_DIR}/include")
add_subdirectory(cli)
