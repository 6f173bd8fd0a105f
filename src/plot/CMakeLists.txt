# Line charts and map mosaics for reports (the octree sweep's figures). The raster, the 5x7 font,
# the colour maps, the axis ticks and the PNG writer are the map module's private ones
# (src/map/detail), hence pipewall_map.
pipewall_add_module(plot
    SOURCES
        line_plot.cpp
        mosaic.cpp
    PUBLIC_DEPS pipewall_map)
