# One benchmark executable, one source file per pipeline phase (STYLE S6): add a phase's file to
# this list and nothing else.
set(PIPEWALL_BENCH_SOURCES
    raycast_bench.cpp
)

add_executable(pipewall_bench ${PIPEWALL_BENCH_SOURCES})
target_link_libraries(pipewall_bench PRIVATE pipewall::pipewall benchmark::benchmark_main pipewall_warnings)
