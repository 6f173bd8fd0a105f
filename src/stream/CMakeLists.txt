# Debian libzmq3-dev + cppzmq-dev (transport), libzstd-dev and zlib1g-dev (codecs, CRC),
# found through pkg-config; depth images are read with libpng and libtiff (libpng-dev,
# libtiff-dev).
find_package(PkgConfig REQUIRED)
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)
# GLOBAL: the loopback tests talk ZeroMQ too.
pkg_check_modules(PIPEWALL_ZMQ REQUIRED IMPORTED_TARGET GLOBAL libzmq)
pkg_check_modules(PIPEWALL_ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(PIPEWALL_ZLIB REQUIRED IMPORTED_TARGET zlib)

pipewall_add_module(stream
    SOURCES frame.cpp depth_image_file.cpp synthetic_frame.cpp organized_filters.cpp organized_sor.cpp organized_ror.cpp
            frame_voxel_grid.cpp frame_codec.cpp stream.cpp
            detail/frame_server.cpp
            reduced_frame.cpp merged_sink.cpp recording.cpp depth_camera.cpp
            stream_settings.cpp filter_sweep_settings.cpp
    PUBLIC_DEPS pipewall_filters
    PRIVATE_DEPS pipewall_io pipewall_json PkgConfig::PIPEWALL_ZMQ PkgConfig::PIPEWALL_ZSTD PkgConfig::PIPEWALL_ZLIB
                 TBB::tbb PNG::PNG TIFF::TIFF)
# The frame filters must round their float distances exactly as the k-d tree oracle does.
set_source_files_properties(organized_filters.cpp organized_sor.cpp organized_ror.cpp
    frame_voxel_grid.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# The SOR's AVX2 search kernels, chosen at run time on CPUs that have AVX2.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
    target_sources(pipewall_stream PRIVATE window_kernels_avx2.cpp)
    set_source_files_properties(window_kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS
                                "-mavx2;-ffp-contract=off")
endif()
if(PIPEWALL_WITH_FREENECT)
    pkg_check_modules(PIPEWALL_FREENECT REQUIRED IMPORTED_TARGET GLOBAL libfreenect)
    target_sources(pipewall_stream PRIVATE kinect_camera.cpp)
    target_link_libraries(pipewall_stream PRIVATE PkgConfig::PIPEWALL_FREENECT)
    set_source_files_properties(depth_camera.cpp PROPERTIES COMPILE_DEFINITIONS PIPEWALL_WITH_FREENECT=1)
else()
    set_source_files_properties(depth_camera.cpp PROPERTIES COMPILE_DEFINITIONS PIPEWALL_WITH_FREENECT=0)
endif()
