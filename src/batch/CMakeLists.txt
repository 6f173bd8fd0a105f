pipewall_add_module(batch
    SOURCES manifest.cpp batch.cpp
    PRIVATE_DEPS pipewall_pipeline pipewall_map pipewall_io nlohmann_json::nlohmann_json)
