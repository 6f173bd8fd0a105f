# Figures for reports and papers: line charts, map figures and map mosaics, drawn with PLplot's
# cairo drivers (SVG, PDF; PNGs by extcairo onto a cairo picture of our own, encoded with libpng
# outside PLplot's lock). PLplot, cairo and libpng are private to this module; PLplot's drivers
# are loaded at run time from Debian's plplot-driver-cairo.
# Through pkg-config: Debian 12's plplotConfig.cmake imports every binding (Tcl, Ada, OCaml, ...)
# and fails unless all of them are installed.
find_package(PkgConfig REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(PNG REQUIRED)
pipewall_add_module(plot
    SOURCES
        colour_map.cpp
        line_plot.cpp
        map_figure.cpp
        mosaic.cpp
        detail/map_drawing.cpp
        detail/plot_stream.cpp
    PRIVATE_DEPS pipewall_io PkgConfig::PLPLOT PkgConfig::CAIRO PNG::PNG)
