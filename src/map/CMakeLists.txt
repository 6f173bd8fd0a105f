# Debian 12 libopenexr-dev (3.1): maps are OpenEXR files, written and read through its C++ API.
find_package(OpenEXR CONFIG REQUIRED)

pipewall_add_module(map
    SOURCES
        thickness_map.cpp
        hole_filling.cpp
        metal_loss.cpp
        compare.cpp
        compare_settings.cpp
        crop_map.cpp
        resample_map.cpp
        map_image_io.cpp
        map_regions.cpp
        coverage.cpp
    PUBLIC_DEPS pipewall_io pipewall_plot
    PRIVATE_DEPS OpenEXR::OpenEXR pipewall_json)
