pipewall_add_module(measure
    SOURCES embree_ray_caster.cpp thickness.cpp
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS embree TBB::tbb)
