pipewall_add_tests(measure
    SOURCES embree_ray_caster_test.cpp thickness_test.cpp normal_thickness_test.cpp
    DEPS pipewall_measure pipewall_core)
