#pragma once

#include <cmath>
#include <cstddef>

namespace pipewall::detail {

/// SOR's threshold, accumulated as pcl::StatisticalOutlierRemoval does so that the kept points
/// are PCL's: the float mean distances and their float squares summed in double, then
/// mean + multiplier · sample standard deviation. Shared by the unorganized SOR (filters) and the
/// organized one (stream), which must keep the same points.
class SorThreshold {
   public:
    void Add(float mean_distance) {
        const float square = mean_distance * mean_distance;
        sum_ += mean_distance;
        squared_sum_ += square;
        ++count_;
    }
    /// Over the distances added so far (at least two).
    double Threshold(double multiplier) const {
        const double count = static_cast<double>(count_);
        const double variance = (squared_sum_ - sum_ * sum_ / count) / (count - 1.0);
        return sum_ / count + multiplier * std::sqrt(variance);
    }

   private:
    double sum_ = 0.0;
    double squared_sum_ = 0.0;
    std::size_t count_ = 0;
};

}  // namespace pipewall::detail
