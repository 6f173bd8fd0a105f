# One benchmark executable, one source file per pipeline phase (STYLE S6): add a phase's file to
# this list and nothing else.
set(PIPEWALL_BENCH_SOURCES
    raycast_bench.cpp
    octree_bench.cpp
    filters_bench.cpp
    recon_bench.cpp
    stream_filter_bench.cpp
    mesh_decimation_bench.cpp
)

add_executable(pipewall_bench ${PIPEWALL_BENCH_SOURCES})
# PCL's own filters are the reference the filter benchmarks run beside ours.
target_compile_definitions(pipewall_bench PRIVATE
    PIPEWALL_REAL_DATA_DIR="${PROJECT_BINARY_DIR}/tests/data/real")
target_include_directories(pipewall_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
# The decimation benchmark measures its bound with the tests' independent sampled distance.
target_include_directories(pipewall_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(pipewall_bench PRIVATE pipewall::pipewall pipewall_octree pipewall_reference
    benchmark::benchmark_main
    pcl_filters pcl_search pcl_kdtree pcl_octree pcl_common pipewall_warnings
    # The ray-casting baselines are written on Embree directly.
    embree TBB::tbb)
