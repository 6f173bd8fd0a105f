# The browser test needs Debian's chromium (a test dependency, installed by scripts/dev.sh test).
# It is always registered: without chromium it fails and says so rather than being skipped.
find_program(PIPEWALL_CHROMIUM NAMES chromium chromium-browser)
if(NOT PIPEWALL_CHROMIUM)
    message(WARNING "chromium not found: HtmlReport.ChromiumRendersTheMapWithoutConsoleErrors "
                    "will FAIL (apt-get install chromium)")
    set(PIPEWALL_CHROMIUM "")
endif()
pipewall_add_tests(report
    SOURCES html_report_test.cpp
    DEPS pipewall_report pipewall_plot OpenImageIO::OpenImageIO)
target_compile_definitions(pipewall_report_tests PRIVATE PIPEWALL_CHROMIUM="${PIPEWALL_CHROMIUM}")
