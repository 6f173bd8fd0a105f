# PCL's implementations of what pipewall implements itself, to compare with: linked by the CLI's
# comparison commands, the tests and the benchmarks, never by another module.
pipewall_add_module(reference
    SOURCES pcl_frame_filters.cpp
    PUBLIC_DEPS pipewall_stream
    PRIVATE_DEPS pcl_common pcl_filters pcl_search pcl_kdtree)
target_include_directories(pipewall_reference SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
