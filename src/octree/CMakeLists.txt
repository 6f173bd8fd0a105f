pipewall_add_module(octree
    SOURCES octree_ray_caster.cpp octree_measurement.cpp
    PUBLIC_DEPS pipewall_map pipewall_measure
    PRIVATE_DEPS pcl_octree pcl_common TBB::tbb)
# PCL's headers are noisy under -Wall -Wextra; they are not ours to fix.
target_include_directories(pipewall_octree SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
