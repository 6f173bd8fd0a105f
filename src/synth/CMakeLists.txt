pipewall_add_module(synth
    SOURCES pipe_model.cpp sample_scan.cpp tessellate.cpp synth_pipe.cpp synth_report.cpp
        synth_output.cpp synth_settings.cpp
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS pipewall_io TBB::tbb pipewall_json)
