#pragma once

#include <string>

#include "map/detail/raster.h"

namespace pipewall::detail {

/// Writes `canvas` as an 8-bit RGB PNG at `path`, atomically (a failed write leaves no file).
/// Throws IoError naming `path` when OpenImageIO cannot create, write or close the file.
void WriteCanvasPng(const std::string& path, const Canvas& canvas);

}  // namespace pipewall::detail
