pipewall_add_module(batch
    SOURCES manifest.cpp batch.cpp batch_settings.cpp
    PRIVATE_DEPS pipewall_pipeline pipewall_map pipewall_io pipewall_json nlohmann_json::nlohmann_json)
