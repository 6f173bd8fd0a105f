pipewall_add_tests(plot
    SOURCES line_plot_test.cpp map_figure_test.cpp mosaic_test.cpp png_encoding_test.cpp
    DEPS pipewall_plot OpenImageIO::OpenImageIO)
# png_encoding_test.cpp compares PlotStream's PNGs with PLplot's own pngcairo device: it draws
# with PLplot and reaches the module's private header.
find_package(PkgConfig REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pipewall_private_include_root(plot plot_private_root)
target_include_directories(pipewall_plot_tests PRIVATE ${plot_private_root})
target_link_libraries(pipewall_plot_tests PRIVATE PkgConfig::PLPLOT PkgConfig::CAIRO)
