#include "pipewall/filters/filter_chain.h"

#include <array>
#include <chrono>
#include <utility>

#include "filters/detail/filter_support.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "filters";

// Index i names alternative i of FilterParams.
constexpr std::array<std::string_view, std::variant_size_v<FilterParams>> kTypeNames{
    "filters.crop", "filters.passthrough", "filters.voxelgrid", "filters.ror", "filters.sor"};

template <std::size_t I = 0>
FilterParams DefaultParamsAt(std::size_t index) {
    if constexpr (I < std::variant_size_v<FilterParams>) {
        if (index == I) return FilterParams(std::in_place_index<I>);
        return DefaultParamsAt<I + 1>(index);
    } else {
        return FilterParams{};
    }
}

struct RunStage {
    const PointCloud& cloud;
    FilterResult operator()(const CropBoxParams& p) const { return CropBox(cloud, p); }
    FilterResult operator()(const PassThroughParams& p) const { return PassThrough(cloud, p); }
    FilterResult operator()(const VoxelGridParams& p) const { return VoxelDownsample(cloud, p); }
    FilterResult operator()(const RadiusOutlierParams& p) const {
        return RemoveRadiusOutliers(cloud, p);
    }
    FilterResult operator()(const StatisticalOutlierParams& p) const {
        return RemoveStatisticalOutliers(cloud, p);
    }
};

std::string KnownTypes() {
    std::string list;
    for (std::string_view name : kTypeNames) {
        if (!list.empty()) list += ", ";
        list += name;
    }
    return list;
}

}  // namespace

std::string_view FilterTypeName(const FilterParams& params) { return kTypeNames[params.index()]; }

FilterStage MakeFilterStage(FilterParams params) {
    FilterStage stage;
    stage.type = std::string(FilterTypeName(params));
    stage.params = std::move(params);
    return stage;
}

FilterStage MakeDefaultFilterStage(std::string_view type) {
    for (std::size_t i = 0; i < kTypeNames.size(); ++i) {
        if (kTypeNames[i] == type) return MakeFilterStage(DefaultParamsAt(i));
    }
    throw ConfigError(std::string(kWhere) + ": unknown stage type (known: " + KnownTypes() +
                      "), got \"" + std::string(type) + "\"");
}

void FilterStage::Validate() const {
    if (type != FilterTypeName(params)) {
        throw ConfigError(std::string(kWhere) + ": stage type \"" + type + "\" does not match its "
                          "params (" + std::string(FilterTypeName(params)) + "), got \"" + type +
                          "\"");
    }
    std::visit([](const auto& p) { p.Validate(); }, params);
}

FilterChainResult RunFilterChain(const PointCloud& cloud, const std::vector<FilterStage>& stages) {
    for (const FilterStage& stage : stages) stage.Validate();
    detail::CheckFilterInput(cloud, kWhere);
    FilterChainResult result;
    result.cloud = cloud;
    for (const FilterStage& stage : stages) {
        FilterResult out = std::visit(RunStage{result.cloud}, stage.params);
        result.stages.push_back(
            {stage.type, out.points_in, out.points_out, out.seconds, std::move(out.detail)});
        result.cloud = std::move(out.cloud);
    }
    return result;
}

}  // namespace pipewall
