pipewall_add_module(io
    SOURCES atomic_file.cpp
            point_cloud_io.cpp
            mesh_io.cpp
            detail/binary.cpp
            detail/geometry_checks.cpp
            detail/lzf.cpp
            detail/mapped_file.cpp
            detail/pcd_format.cpp
            detail/ply_format.cpp
            detail/text_parse.cpp)
