# The internals several modules share (timing, number formatting, the k-d tree adaptor, k nearest
# neighbours, the point hash grid), header only and never part of the public API: each module
# links it privately.
find_package(nanoflann REQUIRED)  # Debian libnanoflann-dev, header only
pipewall_private_include_root(core core_root)
add_library(pipewall_core INTERFACE)
target_include_directories(pipewall_core INTERFACE ${core_root}
    ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include)
target_link_libraries(pipewall_core INTERFACE Eigen3::Eigen nanoflann::nanoflann TBB::tbb)
