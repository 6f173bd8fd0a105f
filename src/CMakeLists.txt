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
add_subdirectory(batch)
add_subdirectory(sweep)
add_subdirectory(stream)

add_library(pipewall INTERFACE)
add_library(pipewall::pipewall ALIAS pipewall)
target_link_libraries(pipewall INTERFACE pipewall_batch pipewall_sweep pipewall_pipeline pipewall_plot
    pipewall_recon pipewall_measure
    pipewall_octree pipewall_synth pipewall_stream pipewall_filters pipewall_frame pipewall_io pipewall_map)
