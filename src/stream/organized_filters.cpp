#include "pipewall/stream/organized_filters.h"

#include <chrono>
#include <cstdint>
#include <sstream>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "core/timing.h"
#include "pipewall/error.h"
#include "stream/detail/frame_selection.h"
#include "stream/detail/frame_window.h"
#include "stream/detail/organized_runs.h"

namespace pipewall {

namespace {

double ParseNumber(const std::string& text, const std::string& spec) {
    try {
        std::size_t used = 0;
        const double value = std::stod(text, &used);
        if (used == text.size()) return value;
    } catch (const std::exception&) {
    }
    throw ConfigError("stream.filter: \"" + text + "\" is not a number, got \"" + spec + "\"");
}
// The unorganized pipewall filter's selection, mapped back to pixels.
template <class Run>
FrameFilterResult SelectThroughCloud(const Frame& frame, Run run) {
    std::vector<std::uint32_t> kept;
    try {
        kept = run(ToPointCloud(frame)).kept_indices;
    } catch (const InputError&) {
        // "every point was removed" is a valid stream frame; other input errors were ruled out.
    }
    return KeepFrameSelection(frame, kept);
}

}  // namespace

const StatisticalOutlierParams* SorParamsOf(const FrameFilterParams& params) {
    if (const auto* sor = std::get_if<StatisticalOutlierParams>(&params)) return sor;
    if (const auto* windowed = std::get_if<WindowedOutlierParams>(&params)) return &windowed->sor;
    return nullptr;
}

void ValidateFrameFilter(const FrameFilterParams& params) {
    if (const auto* windowed = std::get_if<WindowedOutlierParams>(&params)) windowed->Validate();
    if (const auto* sor = SorParamsOf(params)) {
        sor->Validate();
        if (sor->mean_k <= 0) {
            throw ConfigError("stream.filter.sor: mean_k must be > 0, got " +
                              std::to_string(sor->mean_k));
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        ror->Validate();
        if (!(ror->radius > 0.0)) {
            std::ostringstream message;
            message << "stream.filter.ror: radius must be > 0, got " << ror->radius;
            throw ConfigError(message.str());
        }
    } else {
        std::visit([](const auto& p) { p.Validate(); }, params);
    }
}

void WindowedOutlierParams::Validate() const {
    if (half_window < 1 || half_window > detail::kMaxWindow) {
        throw ConfigError("stream.filter.sorwindow: half_window must be in [1, " +
                          std::to_string(detail::kMaxWindow) + "], got " + std::to_string(half_window));
    }
}

FrameFilterResult FilterFrame(const Frame& frame, const FrameFilterParams& params) {
    const auto start = std::chrono::steady_clock::now();
    ValidateFrameFilter(params);
    FrameFilterResult result = detail::StartResult(frame);
    if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        detail::MaskFrame(frame, result, [&](std::size_t pixel) {
            return PassThroughKeeps(
                *pass, PassThroughFieldValue(frame.points[pixel], pass->field));
        });
    } else if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        detail::RunFrameVoxelGrid(frame, *voxel, result);
    } else if (const auto* sor = SorParamsOf(params)) {
        if (frame.organized) {
            const auto* windowed = std::get_if<WindowedOutlierParams>(&params);
            detail::RunStatisticalOrganized(frame, *sor, windowed ? windowed->half_window : 0,
                                            result);
        } else {
            result = SelectThroughCloud(frame, [&](const PointCloud& c) {
                return RemoveStatisticalOutliers(c, *sor);
            });
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        if (frame.organized) {
            detail::RunRadiusOrganized(frame, *ror, result);
        } else {
            result = SelectThroughCloud(
                frame, [&](const PointCloud& c) { return RemoveRadiusOutliers(c, *ror); });
        }
    }
    result.seconds = detail::SecondsSince(start);
    return result;
}

FrameFilterResult KeepFrameSelection(const Frame& frame, const std::vector<std::uint32_t>& kept) {
    FrameFilterResult result = detail::StartResult(frame);
    std::vector<std::uint8_t> keep(result.points_in, 0);
    for (const std::uint32_t i : kept) {
        if (i >= keep.size()) {
            throw InputError("stream.filter: kept point " + std::to_string(i) + " of a frame of " +
                             std::to_string(keep.size()) + " finite points");
        }
        keep[i] = 1;
    }
    std::size_t finite = 0;  // MaskFrame asks about the finite pixels in order
    detail::MaskFrame(frame, result, [&](std::size_t) { return keep[finite++] != 0; });
    return result;
}

FrameFilterResult ReplaceFramePoints(const Frame& frame, std::vector<Eigen::Vector3f> points) {
    FrameFilterResult result = detail::StartResult(frame);
    detail::SetUnorganized(result, std::move(points));
    return result;
}

std::string FrameFilterName(const FrameFilterParams& params) {
    switch (params.index()) {
        case 0: return "passthrough";
        case 1: return "voxelgrid";
        case 2: return "sor";
        case 3: return "ror";
        default: return "sorwindow";
    }
}

FrameFilterParams ParseFrameFilter(const std::string& spec) {
    std::vector<std::string> parts;
    std::stringstream stream(spec);
    for (std::string part; std::getline(stream, part, ':');) parts.push_back(part);
    const auto expect = [&](std::size_t count, const char* form) {
        if (parts.size() != count) {
            throw ConfigError(std::string("stream.filter: expected ") + form + ", got \"" + spec +
                              "\"");
        }
    };
    if (parts.empty()) throw ConfigError("stream.filter: empty filter spec, got \"\"");
    FrameFilterParams params;
    if (parts[0] == "passthrough") {
        expect(4, "passthrough:<x|y|z>:<min>:<max>");
        PassThroughParams pass;
        if (parts[1] == "x") {
            pass.field = PassThroughField::kX;
        } else if (parts[1] == "y") {
            pass.field = PassThroughField::kY;
        } else if (parts[1] == "z") {
            pass.field = PassThroughField::kZ;
        } else {
            throw ConfigError("stream.filter: passthrough field must be x, y or z, got \"" +
                              parts[1] + "\"");
        }
        pass.min = ParseNumber(parts[2], spec);
        pass.max = ParseNumber(parts[3], spec);
        params = pass;
    } else if (parts[0] == "voxelgrid") {
        expect(2, "voxelgrid:<leaf>");
        params = VoxelGridParams{ParseNumber(parts[1], spec)};
    } else if (parts[0] == "sor") {
        expect(3, "sor:<K>:<m>");
        StatisticalOutlierParams sor;
        sor.mean_k = static_cast<int>(ParseNumber(parts[1], spec));
        sor.multiplier = ParseNumber(parts[2], spec);
        params = sor;
    } else if (parts[0] == "sorwindow") {
        if (parts.size() != 4) expect(3, "sorwindow:<K>:<m>[:<w>]");
        WindowedOutlierParams windowed;
        windowed.sor.mean_k = static_cast<int>(ParseNumber(parts[1], spec));
        windowed.sor.multiplier = ParseNumber(parts[2], spec);
        if (parts.size() == 4) windowed.half_window = static_cast<int>(ParseNumber(parts[3], spec));
        params = windowed;
    } else if (parts[0] == "ror") {
        expect(3, "ror:<r>:<K>");
        RadiusOutlierParams ror;
        ror.radius = ParseNumber(parts[1], spec);
        ror.min_neighbors = static_cast<int>(ParseNumber(parts[2], spec));
        params = ror;
    } else {
        throw ConfigError(
            "stream.filter: unknown filter (passthrough, voxelgrid, sor, ror, sorwindow), got \"" +
            parts[0] + "\"");
    }
    ValidateFrameFilter(params);
    return params;
}

}  // namespace pipewall
