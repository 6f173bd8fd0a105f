#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <vector>

#include "pipewall/recon/implicit_field.h"
#include "pipewall/types.h"

namespace pipewall {

/// Parameters of the RIMLS field (Öztireli, Guennebaud & Gross 2009, "Feature Preserving Point
/// Set Surfaces based on Non-Linear Kernel Regression"). Defaults are the paper-1 settings.
struct RimlsParams {
    /// F: support radius rho_i = F · h_i of every sample, in [1.4, 4].
    double filter_scale = 2.0;
    /// Residual weight width relative to rho_i: exp(-((r_i - f) / (sigma_r rho_i))^2); 0 turns
    /// the residual weight off (as MeshLab), >= 0.
    double sigma_r = 0.5;
    /// Normal weight width: exp(-|n_i - grad f|^2 / sigma_n^2), in [0.1, 4]; lower = sharper.
    double sigma_n = 1.0;
    /// Refitting passes per evaluation (1 = plain IMLS), >= 1. Passes stop early once
    /// |delta grad f|^2 <= 1e-3.
    int max_fitting_iterations = 5;
    /// Newton steps of Project(), >= 1.
    int max_projection_iterations = 30;
    /// Project() stops when |f| <= projection_threshold × the local h, > 0.
    double projection_threshold = 1e-4;
    /// Neighbours (self included) of the density estimate h_i = 2 sqrt(d_k^2 / k), >= 2.
    int density_k = 16;
    /// h_i is clamped to these percentiles of all h_i so that one sparse point cannot force a
    /// huge support, 0 <= low < high <= 100. The high clamp sits at 99, not lower: outliers are
    /// filtered before RIMLS, and a lower clamp starves the sparsest stretches of a scan (a
    /// density ratio of 5 is common) of supports, which leaves holes in the mesh there (on the
    /// issue's synth pipe, seed 1, 95 left 310 pixels unmeasured outside the true holes, 99.9
    /// left 102), nor higher: then outlier clusters that survive the filters near a pipe end
    /// get supports large enough to bend the wall (0.8 mm at 99.9 on seed 2, 0.3 mm at 99).
    double h_clamp_low_percentile = 5.0;
    double h_clamp_high_percentile = 99.0;
    /// Domain test: a point is inside the field's domain with at least this many samples whose
    /// support contains it (and, for F > 2, one within 2 h_i, as MeshLab), >= 1.
    int min_neighbors = 4;

    /// Throws ConfigError naming the first field out of range.
    void Validate() const;
};

/// Everything one evaluation computed, for diagnostics and tests.
struct RimlsEvaluation {
    double value = 0.0;                                  ///< f, mm
    Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  ///< grad f (|grad f| ~ 1 on the surface)
    int neighbors = 0;                                   ///< samples whose support ball contains x
    int iterations = 0;                                  ///< refitting passes run
    double local_h = 0.0;  ///< phi-weighted mean h_i of the neighbours, mm
    /// Distance from x to the nearest neighbour, in units of that neighbour's h_i (the data's
    /// local spacing is about 0.9 h): how far x lies from the data, where the field itself is
    /// defined up to F·h past it.
    double nearest_sample_h = 0.0;
    /// Smallest residual and normal weight of the last pass (1 in the first, unweighted pass).
    double min_residual_weight = 1.0;
    double min_normal_weight = 1.0;
};

namespace detail {
struct KNearest;
}

/// The RIMLS implicit surface of one wall's oriented samples: f > 0 on the side the normals point
/// to, undefined (Evaluate returns false) where fewer than min_neighbors supports reach. All
/// queries are const and thread-safe; sums are evaluated in double around a local origin and in a
/// fixed order, so results do not depend on the thread count.
class RimlsField : public ImplicitField {
   public:
    /// Builds the field from `oriented` (points with unit, consistently oriented normals, mm).
    /// Throws ConfigError on bad params, InputError when normals are missing, zero or non-finite,
    /// or the cloud has fewer than max(2, min_neighbors) points.
    explicit RimlsField(const PointCloud& oriented, const RimlsParams& params = {});
    /// As above, with the samples' nearest neighbours already found (by the normal estimation,
    /// at least density_k per row) instead of a search of its own.
    RimlsField(const PointCloud& oriented, const RimlsParams& params,
               const detail::KNearest& neighbours);
    /// Releases the samples and the neighbour grid.
    ~RimlsField() override;
    /// Movable, not copyable (the grid can be large).
    RimlsField(RimlsField&&) noexcept;
    /// Movable, not copyable.
    RimlsField& operator=(RimlsField&&) noexcept;

    /// f and grad f at `x` (mm) after the refitting passes; false outside the domain (fewer than
    /// min_neighbors supports contain x), for non-finite x, or when every robust weight vanishes.
    bool Evaluate(const Eigen::Vector3d& x, double& value,
                  Eigen::Vector3d* gradient) const override;
    /// Newton steps x <- x - f grad f / |grad f|^2 (each step at most the local h long) until
    /// |f| <= projection_threshold × local h or max_projection_iterations steps. Returns true
    /// with the last position when the cap is reached while the field stays defined.
    bool Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const override;
    /// One ball per sample: its position and its support radius rho_i = F · h_i, mm.
    void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                      std::vector<float>& radii) const override;

    /// Evaluates at `x` and fills every diagnostic; returns false where Evaluate would.
    bool EvaluateDetailed(const Eigen::Vector3d& x, RimlsEvaluation& out) const;

    /// Number of samples.
    std::size_t size() const;
    /// Mean distance from a sample to its nearest other sample, mm.
    double mean_spacing() const;
    /// Mean h_i after clamping, mm.
    double mean_h() const;
    /// Largest support radius F · h_i, mm.
    double max_support_radius() const;
    /// Bounding box of the samples, mm.
    const Aabb& sample_bounds() const;
    /// The parameters the field was built with.
    const RimlsParams& params() const;

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace pipewall
