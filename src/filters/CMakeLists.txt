pipewall_add_module(filters
    SOURCES crop_box.cpp filter_chain.cpp filter_support.cpp outlier_removal.cpp pass_through.cpp
            point_resolution.cpp voxel_grid.cpp
    PRIVATE_DEPS TBB::tbb)
# The filters reproduce PCL's float arithmetic bit for bit; a fused multiply-add (-march with FMA)
# would change the rounding of squared distances and sums.
set_source_files_properties(outlier_removal.cpp point_resolution.cpp voxel_grid.cpp
    PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
