pipewall_add_tests(octree
    SOURCES octree_ray_caster_test.cpp
    DEPS pipewall_octree)
