# tests of the io module; PCL's own PCD writer and loader serve as the independent producer and
# oracle for the PCD reader. libpcl_io is linked by file, so that these tests do not depend on its
# imported target's link interface, which reaches VTK::mpi and needs MPI::MPI_C (found only when
# the project enables the C language).
find_library(PIPEWALL_PCL_IO_LIBRARY pcl_io REQUIRED)
pipewall_add_tests(io
    SOURCES atomic_file_test.cpp point_cloud_io_test.cpp mesh_io_test.cpp
    DEPS pipewall_io ${PIPEWALL_PCL_IO_LIBRARY} pcl_common)
target_include_directories(pipewall_io_tests SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
