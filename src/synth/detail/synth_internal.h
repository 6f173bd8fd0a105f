#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>

namespace pipewall::detail {

/// Angle difference wrapped to (−π, π].
inline double WrapAngleDifference(double d) {
    d = std::remainder(d, 2.0 * M_PI);
    return d <= -M_PI ? d + 2.0 * M_PI : d;
}

/// Angle wrapped to [0, 2π).
inline double WrapAngle(double t) {
    t = std::fmod(t, 2.0 * M_PI);
    return t < 0.0 ? t + 2.0 * M_PI : t;
}

/// An independent generator for (seed, stream, index): every random quantity of a synthetic pipe
/// comes from its own stream, so adding chunks or threads never shifts another stream's draws.
inline std::mt19937_64 MakeRandomStream(std::uint64_t seed, std::uint32_t stream,
                                        std::uint32_t index = 0) {
    std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                      stream, index};
    return std::mt19937_64(seq);
}

/// Random streams of a synthetic pipe.
enum RandomStream : std::uint32_t {
    kPitStream = 1,
    kHoleStream = 2,
    kDensityStream = 3,
    kClusterStream = 4,
    kSparseStream = 5,
    kWallChunkStream = 6,
};

template <typename T>
std::string ToText(const T& value) {
    std::ostringstream out;
    out << value;
    return out.str();
}

}  // namespace pipewall::detail
