pipewall_add_tests(plot
    SOURCES line_plot_test.cpp map_figure_test.cpp mosaic_test.cpp
    DEPS pipewall_plot OpenImageIO::OpenImageIO)
