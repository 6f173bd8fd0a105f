#pragma once

#include <Eigen/Core>
#include <vector>

namespace pipewall {

/// A signed implicit function f over space, positive on the side the surface normals point to,
/// that may be undefined away from its data. The marching-cubes extractor sees only this.
class ImplicitField {
   public:
    virtual ~ImplicitField() = default;

    /// Evaluates f (and its gradient when `gradient` is non-null) at `x`, mm. Returns false where
    /// the field is undefined (no samples in range): an undefined value is never zero.
    /// Must be thread-safe: the extractor calls it from many threads at once.
    virtual bool Evaluate(const Eigen::Vector3d& x, double& value,
                          Eigen::Vector3d* gradient) const = 0;

    /// Moves `x` onto the zero set (in place) and returns true, or returns false and leaves `x`
    /// unchanged when the field is undefined along the way. `normal` receives the unit gradient.
    virtual bool Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const = 0;

    /// Where the field can be defined: balls (centre, radius) whose union contains its whole
    /// domain. The extractor evaluates only grid corners inside this narrow band.
    virtual void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                              std::vector<float>& radii) const = 0;
};

}  // namespace pipewall
