# Two people build this module side by side (RIMLS field and normals; marching cubes and walls),
# so its sources are collected rather than listed.
file(GLOB recon_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/detail/*.cpp)
if(NOT recon_sources)
    return()
endif()
pipewall_add_module(recon
    SOURCES ${recon_sources}
    PUBLIC_DEPS pipewall_map
    PRIVATE_DEPS TBB::tbb OpenMeshCore OpenMeshTools)
# OpenMesh's VectorT is left uninitialised by its default constructor on purpose (its properties
# push_back(T()) then copy it); GCC 12 at -O3 flags that inside OpenMesh's own headers.
set_source_files_properties(detail/half_edge_mesh.cpp mesh_decimation.cpp
    PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
