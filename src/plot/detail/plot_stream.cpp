#include "plot/detail/plot_stream.h"

#include <plplot.h>

#include <filesystem>
#include <fstream>

#include "pipewall/error.h"

namespace pipewall::detail {
namespace {

std::mutex& PlplotMutex() {
    static std::mutex mutex;
    return mutex;
}

// PLplot's non-fatal errors (plabort) go to this handler instead of stderr; it only records the
// message, guarded by PlplotMutex like every PLplot call, and Finish() turns it into an IoError.
std::string& AbortMessage() {
    static std::string message;
    return message;
}

void RecordAbort(PLCHAR_VECTOR message) {
    if (AbortMessage().empty()) AbortMessage() = message;
}

const char* DeviceOf(FigureFormat format) {
    switch (format) {
        case FigureFormat::kSvg:
            return "svg";
        case FigureFormat::kPdf:
            return "pdfcairo";
        case FigureFormat::kPng:
            break;
    }
    return "pngcairo";
}

}  // namespace

PlotStream::PlotStream(const std::string& path, FigureFormat format, int width_px, int height_px)
    : lock_(PlplotMutex()), path_(path), width_px_(width_px), height_px_(height_px) {
    // PLplot asks on stdin for another name when it cannot open the file and exits after a few
    // tries; find out here instead.
    if (!std::ofstream(path, std::ios::binary)) {
        throw IoError(path + ": cannot create the figure file");
    }
    AbortMessage().clear();
    PLINT stream = 0;
    plmkstrm(&stream);
    plsabort(RecordAbort);
    plsdev(DeviceOf(format));
    plsfnam(path.c_str());
    plspage(0.0, 0.0, width_px, height_px, 0, 0);
    plscolbg(255, 255, 255);
    plinit();
    open_ = true;
    pladv(0);
    plschr(0.0, 0.8);
}

PlotStream::~PlotStream() {
    if (open_) plend1();
}

void PlotStream::Finish() {
    plend1();
    open_ = false;
    std::error_code error;
    const auto size = std::filesystem::file_size(path_, error);
    if (!AbortMessage().empty()) {
        throw IoError(path_ + ": PLplot failed: " + AbortMessage());
    }
    if (error || size == 0) throw IoError(path_ + ": PLplot wrote no figure");
}

void PlotStream::SetColour(PlotColour colour) const {
    // Index 1 is the drawing colour; 0 stays the background.
    plscol0(1, colour[0], colour[1], colour[2]);
    plcol0(1);
}

void PlotStream::SetPixelViewport(double left, double top, double right, double bottom,
                                  double x0, double x1, double y0, double y1) const {
    plvpor(left / width_px_, right / width_px_, 1.0 - bottom / height_px_,
           1.0 - top / height_px_);
    plwind(x0, x1, y0, y1);
}

void PlotStream::SetPageViewport() const {
    SetPixelViewport(0.0, 0.0, width_px_, height_px_, 0.0, width_px_, 0.0, height_px_);
}

}  // namespace pipewall::detail
