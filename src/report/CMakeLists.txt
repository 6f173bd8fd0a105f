# One self-contained HTML page per scan: figures from the plot module embedded as data URIs.
pipewall_add_module(report
    SOURCES html_report.cpp
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS pipewall_plot pipewall_io nlohmann_json::nlohmann_json)
