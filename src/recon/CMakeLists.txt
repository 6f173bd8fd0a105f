# Two people build this module side by side (RIMLS field and normals; marching cubes and walls),
# so its sources are collected rather than listed.
file(GLOB recon_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT recon_sources)
    return()
endif()
pipewall_add_module(recon
    SOURCES ${recon_sources}
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS TBB::tbb OpenMeshCore)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp)
if(NANOFLANN_INCLUDE_DIR)
    target_include_directories(pipewall_recon SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
endif()
