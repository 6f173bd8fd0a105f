pipewall_add_module(sweep
    SOURCES sweep.cpp sweep_outputs.cpp sweep_settings.cpp
    PUBLIC_DEPS pipewall_pipeline pipewall_octree pipewall_plot pipewall_map pipewall_recon
    PRIVATE_DEPS pipewall_measure pipewall_io pipewall_json)
