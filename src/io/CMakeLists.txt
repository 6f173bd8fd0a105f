pipewall_add_module(io
    SOURCES atomic_file.cpp
            file_hash.cpp
            point_cloud_io.cpp
            memory_limit.cpp
            mesh_io.cpp
            detail/binary.cpp
            detail/geometry_checks.cpp
            detail/lzf.cpp
            detail/mapped_file.cpp
            detail/pcd_format.cpp
            detail/ply_format.cpp
            detail/text_parse.cpp)
# XXH3 for the file content hashes (libxxhash-dev: pkg-config only, no CMake package).
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
target_link_libraries(pipewall_io PRIVATE PkgConfig::XXHASH)
