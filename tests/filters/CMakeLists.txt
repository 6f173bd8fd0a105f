# tests of the filters module; PCL is the oracle
add_library(pipewall_filters_test_support STATIC filter_test_support.cpp)
target_include_directories(pipewall_filters_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
    ${PCL_INCLUDE_DIRS})
# The library file, not the pcl_io target: that target's interface drags in VTK::mpi, whose
# MPI::MPI_C needs the C language this C++-only project does not enable.
target_link_libraries(pipewall_filters_test_support PUBLIC pipewall_filters pipewall_test_support
    pcl_common $<TARGET_LINKER_FILE:pcl_io>)

pipewall_add_tests(filters
    SOURCES crop_box_test.cpp pass_through_test.cpp voxel_grid_test.cpp outlier_removal_test.cpp
            point_resolution_test.cpp filter_chain_test.cpp
    DEPS pipewall_filters pipewall_filters_test_support pcl_common pcl_filters pcl_kdtree
         pcl_search)
target_include_directories(pipewall_filters_tests PRIVATE ${PCL_INCLUDE_DIRS})
