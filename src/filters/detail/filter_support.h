#pragma once

#include <chrono>
#include <cstdint>
#include <string_view>
#include <vector>

#include "pipewall/filters/filter_result.h"
#include "pipewall/filters/pass_through.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// Throws InputError `<where>: ...` when the cloud is empty, has a non-finite coordinate, has
/// more points than 32-bit indices address, or has a normals array of the wrong size.
void CheckFilterInput(const PointCloud& cloud, std::string_view where);

/// The points (and normals, when present) at `kept` in input order.
PointCloud SelectPoints(const PointCloud& cloud, const std::vector<std::uint32_t>& kept);

/// Fills `result` from `kept` (input indices, ascending) and stamps the time since `start`.
FilterResult MakeSelectionResult(const PointCloud& cloud, std::vector<std::uint32_t> kept,
                                 std::chrono::steady_clock::time_point start);

/// Seconds since `start`.
double SecondsSince(std::chrono::steady_clock::time_point start);

/// Fixed-notation number for `detail` strings and messages, e.g. "2.5".
std::string FormatNumber(double value);

/// The value a pass-through tests: one coordinate, or the distance from the x axis.
double PassThroughFieldValue(const Eigen::Vector3f& p, PassThroughField field);

/// Whether a pass-through keeps a point whose field value is `value`: inside [min, max], or
/// outside it when negative.
inline bool PassThroughKeeps(const PassThroughParams& params, double value) {
    return (value >= params.min && value <= params.max) != params.negative;
}

/// SOR's threshold, accumulated as pcl::StatisticalOutlierRemoval does so that the kept points
/// are PCL's: the float mean distances and their float squares summed in double, then
/// mean + multiplier · sample standard deviation.
class SorThreshold {
   public:
    void Add(float mean_distance) {
        const float square = mean_distance * mean_distance;
        sum_ += mean_distance;
        squared_sum_ += square;
        ++count_;
    }
    /// Over the distances added so far (at least two).
    double Threshold(double multiplier) const;

   private:
    double sum_ = 0.0;
    double squared_sum_ = 0.0;
    std::size_t count_ = 0;
};

}  // namespace pipewall::detail
