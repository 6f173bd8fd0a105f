pipewall_add_module(pipeline
    SOURCES pipeline.cpp json_config.cpp scale_guard.cpp
    PUBLIC_DEPS pipewall_map pipewall_filters pipewall_frame pipewall_recon pipewall_octree
    PRIVATE_DEPS pipewall_io pipewall_measure pipewall_report pipewall_json)
