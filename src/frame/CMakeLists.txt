pipewall_add_module(frame
    SOURCES pipe_frame.cpp cylinder_fit.cpp
    PRIVATE_DEPS TBB::tbb)
