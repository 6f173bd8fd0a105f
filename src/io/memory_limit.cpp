#include "pipewall/memory_limit.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace pipewall {

double MemoryLimitBytes(double memory_gib) {
    if (!std::isnan(memory_gib)) return memory_gib * 1024.0 * 1024.0 * 1024.0;
    const double pages = static_cast<double>(::sysconf(_SC_PHYS_PAGES));
    const double page_size = static_cast<double>(::sysconf(_SC_PAGESIZE));
    return kDefaultMemoryShare * pages * page_size;
}

std::string FormatGib(double bytes) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3g GiB", bytes / (1024.0 * 1024.0 * 1024.0));
    return text;
}

}  // namespace pipewall
