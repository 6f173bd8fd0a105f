# Line charts and map mosaics for reports (the octree sweep's figures). The raster, the 5x7 font
# and the colour maps are the map module's private ones (src/map/detail), hence pipewall_map.
pipewall_add_module(plot
    SOURCES
        line_plot.cpp
        mosaic.cpp
        detail/axis_ticks.cpp
        detail/png_writer.cpp
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS pipewall_io OpenImageIO::OpenImageIO)
