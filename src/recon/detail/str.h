#pragma once

#include <sstream>
#include <string>

namespace pipewall::detail {

/// Every argument streamed into one string, for error messages ("..., got " + Str(value)).
template <class... Args>
std::string Str(const Args&... args) {
    std::ostringstream s;
    (s << ... << args);
    return s.str();
}

}  // namespace pipewall::detail
