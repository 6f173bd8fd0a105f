file(GLOB recon_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(recon_tests)
    pipewall_add_tests(recon SOURCES ${recon_tests} DEPS pipewall_recon pipewall_io TBB::tbb)
endif()
