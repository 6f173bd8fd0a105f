#pragma once

#include <unistd.h>

#include <chrono>
#include <ctime>
#include <string>

namespace pipewall {

/// The machine a run happens on, for its summary's provenance ("unknown" if it has no name).
inline std::string HostName() {
    char host[256] = {};
    return ::gethostname(host, sizeof host - 1) == 0 ? std::string(host) : std::string("unknown");
}

/// `t` as an ISO 8601 UTC timestamp to the second, e.g. "2026-12-17T05:57:11Z".
inline std::string UtcTimestamp(std::chrono::system_clock::time_point t) {
    const std::time_t seconds = std::chrono::system_clock::to_time_t(t);
    std::tm utc{};
    ::gmtime_r(&seconds, &utc);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return text;
}

}  // namespace pipewall
