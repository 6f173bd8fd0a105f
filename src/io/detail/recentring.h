#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

namespace pipewall::detail {

/// Turns a reader's double coordinates into float points. Enabled, every point is stored as its
/// offset from the file's first finite point, which is kept in double (`origin`): survey frames put
/// scans kilometres from their origin, where float32 steps are 0.25-0.5 mm, while the offsets
/// within one scan keep float's ~1e-7 relative precision. Disabled, it only casts.
class PointRecentring {
   public:
    explicit PointRecentring(bool enabled) : enabled_(enabled) {}

    Eigen::Vector3f Apply(double x, double y, double z) {
        if (!enabled_) return Eigen::Vector3f(float(x), float(y), float(z));
        if (!has_origin_ && std::isfinite(x) && std::isfinite(y) && std::isfinite(z)) {
            origin_ = Eigen::Vector3d(x, y, z);
            has_origin_ = true;
        }
        return Eigen::Vector3f(float(x - origin_.x()), float(y - origin_.y()),
                               float(z - origin_.z()));
    }

    /// Re-centres points a reader stored as plain floats (exact: the differences of nearby floats
    /// are floats).
    void ApplyInPlace(std::vector<Eigen::Vector3f>& points) {
        if (!enabled_) return;
        for (Eigen::Vector3f& p : points) p = Apply(p.x(), p.y(), p.z());
    }

    bool enabled() const { return enabled_; }
    const Eigen::Vector3d& origin() const { return origin_; }
    /// Takes the origin a format reader found itself.
    void SetOrigin(const Eigen::Vector3d& origin) {
        origin_ = origin;
        has_origin_ = true;
    }

   private:
    bool enabled_;
    bool has_origin_ = false;
    Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
};

}  // namespace pipewall::detail
