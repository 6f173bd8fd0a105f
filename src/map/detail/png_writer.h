#pragma once

#include <string>

#include "map/detail/raster.h"

namespace pipewall::detail {

/// OpenImageIO's message for a failure: `specific` (an ImageInput's or ImageOutput's own error)
/// when non-empty, else the global one, else "unknown OpenImageIO error".
std::string OiioError(const std::string& specific);

/// Writes `canvas` as an 8-bit RGB PNG at `path`, atomically (a failed write leaves no file).
/// Throws IoError naming `path` when OpenImageIO cannot create, write or close the file.
void WriteCanvasPng(const std::string& path, const Canvas& canvas);

}  // namespace pipewall::detail
