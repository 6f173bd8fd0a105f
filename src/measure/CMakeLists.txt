pipewall_add_module(measure
    SOURCES embree_ray_caster.cpp thickness.cpp normal_thickness.cpp detail/embree_scene.cpp
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS embree TBB::tbb)
