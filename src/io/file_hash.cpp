#include "pipewall/io/file_hash.h"

#include <xxhash.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {

std::string FileContentHash(const std::string& path) {
    const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"),
                                                               &std::fclose);
    if (!file) throw IoError(path + ": cannot open for hashing: " + std::strerror(errno));
    const std::unique_ptr<XXH3_state_t, XXH_errorcode (*)(XXH3_state_t*)> state(
        XXH3_createState(), &XXH3_freeState);
    XXH3_64bits_reset(state.get());
    std::vector<char> buffer(1 << 20);
    for (;;) {
        const std::size_t read = std::fread(buffer.data(), 1, buffer.size(), file.get());
        XXH3_64bits_update(state.get(), buffer.data(), read);
        if (read < buffer.size()) break;
    }
    if (std::ferror(file.get())) throw IoError(path + ": read error while hashing");
    char text[40];
    std::snprintf(text, sizeof text, "xxh3-64:%016llx",
                  static_cast<unsigned long long>(XXH3_64bits_digest(state.get())));
    return text;
}

}  // namespace pipewall
