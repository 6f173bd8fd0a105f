#include "plot/detail/plot_stream.h"

#include <plplot.h>
#include <png.h>

#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>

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
    return "extcairo";
}

// The rows of a cairo ARGB32 picture as 8-bit PNG rows: RGB when it is opaque (as every figure
// on its white page is), RGBA with the premultiplication undone otherwise, rounding as cairo's
// own PNG writer does, so that the pixels are those pngcairo wrote.
struct PngRows {
    int width = 0;
    int height = 0;
    bool alpha = false;
    std::vector<png_byte> bytes;
};

PngRows RowsOf(cairo_surface_t* surface) {
    PngRows rows;
    rows.width = cairo_image_surface_get_width(surface);
    rows.height = cairo_image_surface_get_height(surface);
    const int stride = cairo_image_surface_get_stride(surface);
    const unsigned char* data = cairo_image_surface_get_data(surface);
    const auto pixel = [&](int x, int y) {
        return reinterpret_cast<const std::uint32_t*>(data +
                                                      static_cast<std::size_t>(y) * stride)[x];
    };
    for (int y = 0; y < rows.height && !rows.alpha; ++y) {
        for (int x = 0; x < rows.width && !rows.alpha; ++x)
            rows.alpha = (pixel(x, y) >> 24) != 0xff;
    }
    const int channels = rows.alpha ? 4 : 3;
    rows.bytes.resize(static_cast<std::size_t>(rows.width) * rows.height * channels);
    png_byte* out = rows.bytes.data();
    for (int y = 0; y < rows.height; ++y) {
        for (int x = 0; x < rows.width; ++x, out += channels) {
            const std::uint32_t p = pixel(x, y);
            const std::uint32_t a = p >> 24;
            for (int c = 0; c < 3; ++c) {
                const std::uint32_t v = (p >> (16 - 8 * c)) & 0xff;
                out[c] = static_cast<png_byte>(a == 0xff ? v : a == 0 ? 0 : (v * 255 + a / 2) / a);
            }
            if (rows.alpha) out[3] = static_cast<png_byte>(a);
        }
    }
    return rows;
}

void RecordPngError(png_structp png, png_const_charp message) {
    auto* error = static_cast<char*>(png_get_error_ptr(png));
    std::snprintf(error, 256, "%s", message);
    png_longjmp(png, 1);
}

// libpng reports errors by longjmp, so this function holds no C++ object; `error` (256 bytes)
// receives libpng's message. Level 2 with no row filter: the figures are large areas of few
// colours, which the filters only blur; against cairo's level 6 with adaptive filters, on the
// 648 x 1088 map figures of a 2 M-point scan, 6 ms instead of 52 for the thickness map at
// 129 KB instead of 138 (sigma: 218 KB in 15 ms instead of 268 KB in 52 ms); level 1 is no
// faster, level 3 and above or any filter cost more time than they save in size.
bool EncodePng(std::FILE* file, const PngRows& rows, char* error) {
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, error, RecordPngError, nullptr);
    if (png == nullptr) {
        std::snprintf(error, 256, "out of memory");
        return false;
    }
    png_infop info = png_create_info_struct(png);
    if (info == nullptr || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, file);
    png_set_IHDR(png, info, static_cast<png_uint_32>(rows.width),
                 static_cast<png_uint_32>(rows.height), 8,
                 rows.alpha ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 2);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
    png_write_info(png, info);
    const std::size_t row_bytes = rows.bytes.size() / static_cast<std::size_t>(rows.height);
    for (int y = 0; y < rows.height; ++y) {
        png_write_row(png, rows.bytes.data() + static_cast<std::size_t>(y) * row_bytes);
    }
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return true;
}

void WritePng(const std::string& path, cairo_surface_t* surface) {
    const PngRows rows = RowsOf(surface);
    std::FILE* file = std::fopen(path.c_str(), "wb");
    if (file == nullptr) throw IoError(path + ": cannot write the figure");
    char error[256] = "";
    const bool encoded = EncodePng(file, rows, error);
    const bool closed = std::fclose(file) == 0;
    if (!encoded) throw IoError(path + ": cannot encode the PNG: " + error);
    if (!closed) throw IoError(path + ": cannot write the figure");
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
    if (format == FigureFormat::kPng) {
        surface_ = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, width_px, height_px);
        context_ = cairo_create(surface_);
        if (cairo_status(context_) != CAIRO_STATUS_SUCCESS) {
            cairo_destroy(context_);
            cairo_surface_destroy(surface_);
            throw IoError(path + ": cannot make a " + std::to_string(width_px) + " x " +
                          std::to_string(height_px) + " picture");
        }
        // The white page pngcairo fills at the start of a page; extcairo leaves that to its
        // caller.
        cairo_set_source_rgb(context_, 1.0, 1.0, 1.0);
        cairo_paint(context_);
    }
    plmkstrm(&stream);
    plsabort(RecordAbort);
    plsdev(DeviceOf(format));
    if (context_ == nullptr) plsfnam(path.c_str());
    plspage(0.0, 0.0, width_px, height_px, 0, 0);
    plscolbg(255, 255, 255);
    plinit();
    open_ = true;
    if (context_ != nullptr) pl_cmd(PLESC_DEVINIT, context_);
    pladv(0);
    plschr(0.0, 0.8);
}

PlotStream::~PlotStream() {
    if (open_) plend1();
    if (context_ != nullptr) cairo_destroy(context_);
    if (surface_ != nullptr) cairo_surface_destroy(surface_);
}

void PlotStream::Finish() {
    plend1();
    open_ = false;
    const std::string abort_message = AbortMessage();
    lock_.unlock();
    if (!abort_message.empty()) throw IoError(path_ + ": PLplot failed: " + abort_message);
    if (surface_ != nullptr) {
        cairo_surface_flush(surface_);
        WritePng(path_, surface_);
    }
    std::error_code error;
    const auto size = std::filesystem::file_size(path_, error);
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

void PlotStream::PaintPixels(const std::vector<std::uint32_t>& argb, int width, int height,
                             double x0, double x1, double y0, double y1) const {
    // The world rectangle in picture pixels, through the viewport and window as PLplot holds
    // them (its window is a little wider than the one asked for, see plwind).
    PLFLT vx0, vx1, vy0, vy1, wx0, wx1, wy0, wy1;
    plgvpd(&vx0, &vx1, &vy0, &vy1);
    plgvpw(&wx0, &wx1, &wy0, &wy1);
    const double px_per_x = (vx1 - vx0) * width_px_ / (wx1 - wx0);
    const double px_per_y = (vy1 - vy0) * height_px_ / (wy1 - wy0);
    const double left = vx0 * width_px_ + (x0 - wx0) * px_per_x;
    const double top = (1.0 - vy0) * height_px_ - (y1 - wy0) * px_per_y;
    cairo_surface_t* image = cairo_image_surface_create_for_data(
        reinterpret_cast<unsigned char*>(const_cast<std::uint32_t*>(argb.data())),
        CAIRO_FORMAT_ARGB32, width, height, width * 4);
    // extcairo's transform (y up, PLplot's device units) stays PLplot's: draw in pixels between
    // save and restore. Without antialiasing the block's edges cover the pixels whose centres
    // they enclose, and the nearest filter gives each the colour of that block.
    cairo_save(context_);
    cairo_identity_matrix(context_);
    cairo_translate(context_, left, top);
    cairo_scale(context_, (x1 - x0) * px_per_x / width, (y1 - y0) * px_per_y / height);
    cairo_set_source_surface(context_, image, 0.0, 0.0);
    cairo_pattern_set_filter(cairo_get_source(context_), CAIRO_FILTER_NEAREST);
    cairo_set_antialias(context_, CAIRO_ANTIALIAS_NONE);
    cairo_rectangle(context_, 0.0, 0.0, width, height);
    cairo_fill(context_);
    cairo_restore(context_);
    cairo_surface_destroy(image);
}

}  // namespace pipewall::detail
