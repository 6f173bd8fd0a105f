# Debian 12's OpenImageIO config lists /usr/include/opencv4 among its include directories even
# when OpenCV is not installed, which CMake rejects at generate time: keep only existing ones.
get_target_property(_oiio_includes OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
if(_oiio_includes)
    set(_oiio_existing "")
    foreach(_dir IN LISTS _oiio_includes)
        if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
            list(APPEND _oiio_existing "${_dir}")
        endif()
    endforeach()
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${_oiio_existing}")
endif()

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
    PRIVATE_DEPS OpenImageIO::OpenImageIO pipewall_json)
