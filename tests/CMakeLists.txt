# OpenImageIO reads the PNG figures back and writes the foreign and hostile EXR and depth images
# of the tests; pipewall itself does not link it (Debian 12's pulls in about 260 shared libraries,
# 0.4 s of start-up).
find_package(OpenImageIO REQUIRED)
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

# The real scans the tests read live in the repository as tests/data/real/<folder>/files.tar.xz
# (half their size); they are unpacked into the build tree at configure time, again whenever an
# archive changes, so a clean clone tests itself with nothing beside it.
set(real_data_dir ${CMAKE_CURRENT_BINARY_DIR}/data/real)
file(GLOB real_archives CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/real/*/files.tar.xz)
if(NOT real_archives)
    message(FATAL_ERROR "tests/data/real/*/files.tar.xz: the real test data is missing")
endif()
foreach(archive IN LISTS real_archives)
    get_filename_component(folder ${archive} DIRECTORY)
    get_filename_component(folder ${folder} NAME)
    set(destination ${real_data_dir}/${folder})
    file(SHA256 ${archive} archive_hash)
    set(unpacked_hash "")
    if(EXISTS ${destination}.sha256)
        file(READ ${destination}.sha256 unpacked_hash)
    endif()
    if(NOT unpacked_hash STREQUAL archive_hash)
        file(REMOVE_RECURSE ${destination})
        file(ARCHIVE_EXTRACT INPUT ${archive} DESTINATION ${destination})
        file(WRITE ${destination}.sha256 ${archive_hash})
    endif()
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${archive})
endforeach()

add_library(pipewall_test_support INTERFACE)
target_include_directories(pipewall_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(pipewall_test_support INTERFACE
    PIPEWALL_REAL_DATA_DIR="${real_data_dir}"
    PIPEWALL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    PIPEWALL_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/samples")

# libfreenect's fakenect playback library takes the place of libfreenect.so.0.5 when its folder
# comes first on LD_LIBRARY_PATH: the Kinect source's tests play recordings through it.
if(PIPEWALL_WITH_FREENECT)
    pkg_get_variable(freenect_libdir libfreenect libdir)
    set(FAKENECT_LIBRARY_DIR ${freenect_libdir}/fakenect)
    if(NOT EXISTS ${FAKENECT_LIBRARY_DIR})
        message(FATAL_ERROR "PIPEWALL_WITH_FREENECT: libfreenect's ${FAKENECT_LIBRARY_DIR} is missing")
    endif()
    target_compile_definitions(pipewall_test_support INTERFACE
        PIPEWALL_FAKENECT_DIR="${FAKENECT_LIBRARY_DIR}")
endif()

add_subdirectory(map)
add_subdirectory(io)
add_subdirectory(frame)
add_subdirectory(filters)
add_subdirectory(synth)
add_subdirectory(measure)
add_subdirectory(octree)
add_subdirectory(recon)
add_subdirectory(plot)
add_subdirectory(pipeline)
add_subdirectory(sweep)
add_subdirectory(stream)
add_subdirectory(report)

# Public headers must not leak third-party types (STYLE S1).
add_test(NAME PublicHeaders.NoThirdPartyIncludes
    COMMAND sh -c "! grep -rnE '^[[:space:]]*#[[:space:]]*include.*(pcl/|embree|OpenMesh|OpenImageIO|nlohmann|tbb/|plplot)' ${PROJECT_SOURCE_DIR}/include")
add_subdirectory(batch)
add_subdirectory(cli)

# Module walls (docs/ARCHITECTURE.md): a module's private include root resolves its own detail/
# headers and no other module's. The first compile is the control: io sees io/detail/.
set(wall_probe ${CMAKE_CURRENT_BINARY_DIR}/module_wall_probe.cpp)
file(WRITE ${wall_probe} "#include \"io/detail/binary.h\"\n")
set(wall_flags -std=c++17 -fsyntax-only -I${PROJECT_SOURCE_DIR}/include -I${PROJECT_BINARY_DIR}/include
    -isystem ${EIGEN3_INCLUDE_DIR})
string(REPLACE ";" " " wall_flags "${wall_flags}")
add_test(NAME ModuleWalls.CrossModuleDetailIncludeIsACompileError
    COMMAND sh -c "${CMAKE_CXX_COMPILER} ${wall_flags} -I${PROJECT_BINARY_DIR}/private_include/io \
${wall_probe} && ! ${CMAKE_CXX_COMPILER} ${wall_flags} -I${PROJECT_BINARY_DIR}/private_include/recon \
-I${PROJECT_BINARY_DIR}/private_include/core ${wall_probe} 2>/dev/null")
