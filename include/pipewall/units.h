#pragma once

#include <array>
#include <optional>
#include <string>

namespace pipewall {

/// Length units a scan file may be written in. pipewall itself works in millimetres (DESIGN §3).
enum class LengthUnit { kMillimetre, kCentimetre, kMetre, kInch };

/// Every unit, in the order reports list them.
inline constexpr std::array<LengthUnit, 4> kLengthUnits{LengthUnit::kMillimetre,
                                                        LengthUnit::kCentimetre,
                                                        LengthUnit::kMetre, LengthUnit::kInch};

/// Millimetres in one `unit`.
inline double MillimetresPer(LengthUnit unit) {
    switch (unit) {
        case LengthUnit::kCentimetre:
            return 10.0;
        case LengthUnit::kMetre:
            return 1000.0;
        case LengthUnit::kInch:
            return 25.4;
        case LengthUnit::kMillimetre:
            break;
    }
    return 1.0;
}

/// The config spelling: "mm", "cm", "m", "in".
inline const char* UnitName(LengthUnit unit) {
    switch (unit) {
        case LengthUnit::kCentimetre:
            return "cm";
        case LengthUnit::kMetre:
            return "m";
        case LengthUnit::kInch:
            return "in";
        case LengthUnit::kMillimetre:
            break;
    }
    return "mm";
}

/// The unit spelled `name` ("mm", "cm", "m", "in"), or nothing.
inline std::optional<LengthUnit> ParseUnit(const std::string& name) {
    for (LengthUnit unit : kLengthUnits) {
        if (name == UnitName(unit)) return unit;
    }
    return std::nullopt;
}

}  // namespace pipewall
