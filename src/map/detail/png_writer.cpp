#include "map/detail/png_writer.h"

#include <OpenImageIO/imageio.h>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"

namespace pipewall::detail {
namespace {

void WritePngFile(const std::string& file, const std::string& path, const Canvas& canvas) {
    // PNG whatever the file is called: the format is named, not guessed from the extension.
    auto out = OIIO::ImageOutput::create("png");
    if (!out) throw IoError(path + ": cannot create a PNG writer: " + OiioError(""));
    const OIIO::ImageSpec spec(canvas.width, canvas.height, 3, OIIO::TypeDesc::UINT8);
    if (!out->open(file, spec)) {
        throw IoError(path + ": cannot open for writing: " + OiioError(out->geterror()));
    }
    if (!out->write_image(OIIO::TypeDesc::UINT8, canvas.pixels.data())) {
        const std::string error = OiioError(out->geterror());
        out->close();
        throw IoError(path + ": cannot write PNG pixels: " + error);
    }
    if (!out->close()) {
        throw IoError(path + ": cannot finish PNG file: " + OiioError(out->geterror()));
    }
}

}  // namespace

std::string OiioError(const std::string& specific) {
    std::string message = specific.empty() ? OIIO::geterror() : specific;
    if (message.empty()) message = "unknown OpenImageIO error";
    return message;
}

void WriteCanvasPng(const std::string& path, const Canvas& canvas) {
    WriteFileAtomically(
        path, [&](const std::string& temporary) { WritePngFile(temporary, path, canvas); });
}

}  // namespace pipewall::detail
