#pragma once

#include <string>

namespace pipewall {

/// The content hash of a file, as "xxh3-64:" and 16 hex digits (XXH3, 64 bits), read in 1 MiB
/// chunks: a few hundred megabytes hash in well under a second. Provenance of a run's inputs and
/// the key by which a batch knows a scan it has already measured. Throws IoError naming the file
/// when it cannot be read.
std::string FileContentHash(const std::string& path);

}  // namespace pipewall
