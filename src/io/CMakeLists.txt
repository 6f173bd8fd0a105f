pipewall_add_module(io
    SOURCES atomic_file.cpp)
