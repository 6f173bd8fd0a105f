#include "pipewall/recon/rimls.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "pipewall/error.h"
#include "core/knn.h"
#include "core/point_grid.h"
#include "recon/detail/str.h"

namespace pipewall {

namespace {

// MeshLab's refit criterion on the squared change of the (dimensionless) gradient.
constexpr double kGradientChangeSq = 1e-3;
// MeshLab's hard-coded domain radius scale (isInDomain): with F > 2 a point must also lie within
// 2 h_i of some neighbour.
constexpr double kDomainRadiusScale = 2.0;

using detail::Str;

void Require(bool ok, const char* what, double got) {
    if (!ok) throw ConfigError(std::string("recon.rimls: ") + what + ", got " + Str(got));
}

// Squared distance from sample i to its j-th neighbour in the field's local coordinates, summed
// as the kd-tree sums it: neighbours found in the input's coordinates then give the h_i a search
// of the local ones would, to the last bit.
float LocalSqDist(const std::vector<Eigen::Vector3f>& local, const detail::KNearest& knn,
                  std::size_t i, int j) {
    const Eigen::Vector3f& a = local[i];
    const Eigen::Vector3f& b = local[knn.indices[i * knn.k + j]];
    float sum = 0.0f;
    for (int d = 0; d < 3; ++d) sum += (a[d] - b[d]) * (a[d] - b[d]);
    return sum;
}

struct Sample {
    float p[3];  // relative to the field's origin
    float n[3];
    float rho2;
    float h;
};

// One neighbour of a query, everything the refit passes need.
struct Neighbour {
    double d[3];  // x - p_i
    double n[3];
    double phi;
    double dphi;  // grad phi_i = dphi * d
    double r;     // (x - p_i) . n_i
    double inv_residual_sq;
    double h;
};

}  // namespace

void RimlsParams::Validate() const {
    Require(filter_scale >= 1.4 && filter_scale <= 4.0, "filter_scale must be in [1.4, 4]",
            filter_scale);
    Require(sigma_r >= 0.0 && std::isfinite(sigma_r), "sigma_r must be >= 0", sigma_r);
    Require(sigma_n >= 0.1 && sigma_n <= 4.0, "sigma_n must be in [0.1, 4]", sigma_n);
    Require(max_fitting_iterations >= 1, "max_fitting_iterations must be >= 1",
            max_fitting_iterations);
    Require(max_projection_iterations >= 1, "max_projection_iterations must be >= 1",
            max_projection_iterations);
    Require(projection_threshold > 0.0 && std::isfinite(projection_threshold),
            "projection_threshold must be > 0", projection_threshold);
    Require(density_k >= 2, "density_k must be >= 2", density_k);
    Require(h_clamp_low_percentile >= 0.0 && h_clamp_low_percentile < 100.0,
            "h_clamp_low_percentile must be in [0, 100)", h_clamp_low_percentile);
    Require(h_clamp_high_percentile > h_clamp_low_percentile && h_clamp_high_percentile <= 100.0,
            "h_clamp_high_percentile must be in (h_clamp_low_percentile, 100]",
            h_clamp_high_percentile);
    Require(min_neighbors >= 1, "min_neighbors must be >= 1", min_neighbors);
}

struct RimlsField::Impl {
    RimlsParams params;
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    Aabb bounds;
    detail::PointGrid grid;
    std::vector<Sample> samples;  // in grid order
    double rho_max = 0.0;
    double mean_spacing = 0.0;
    double mean_h = 0.0;

    // Collects the samples whose ball contains x (x relative to origin) into `nb`; returns false
    // when x lies outside the domain.
    bool Gather(const Eigen::Vector3d& xl, std::vector<Neighbour>& nb) const {
        nb.clear();
        const double sigma_r = params.sigma_r;
        const double domain_scale2 = kDomainRadiusScale * kDomainRadiusScale;
        bool near_enough = params.filter_scale <= kDomainRadiusScale;
        // rho_i are stored as float: widen the box by a hair so a float-rounded ball is never cut.
        const Eigen::Vector3d reach = Eigen::Vector3d::Constant(rho_max * (1.0 + 1e-6));
        thread_local detail::PointGrid::BoxCache cells;
        // Most samples of the box lie outside their support: a branch-free first pass lists the
        // others, so that the test does not mispredict at every hit.
        thread_local std::vector<std::uint32_t> hits;
        std::size_t count = 0;
        grid.ForEachCellInBox(
            xl - reach, xl + reach, cells, [&](std::uint32_t begin, std::uint32_t end) {
                if (hits.size() < count + (end - begin)) hits.resize(2 * (count + (end - begin)));
                std::uint32_t* out = hits.data();
                for (std::uint32_t k = begin; k < end; ++k) {
                    const Sample& s = samples[k];
                    const double dx = xl.x() - s.p[0], dy = xl.y() - s.p[1], dz = xl.z() - s.p[2];
                    out[count] = k;
                    // The clamp t > 0 is the support test: outside rho_i the weight is exactly 0.
                    count += dx * dx + dy * dy + dz * dz < double(s.rho2);
                }
            });
        for (std::size_t j = 0; j < count; ++j) {
            const Sample& s = samples[hits[j]];
            const double dx = xl.x() - s.p[0], dy = xl.y() - s.p[1], dz = xl.z() - s.p[2];
            const double d2 = dx * dx + dy * dy + dz * dz;
            const double inv_rho2 = 1.0 / double(s.rho2);
            const double t = 1.0 - d2 * inv_rho2;
            const double t3 = t * t * t;
            Neighbour q;
            q.d[0] = dx, q.d[1] = dy, q.d[2] = dz;
            q.n[0] = s.n[0], q.n[1] = s.n[1], q.n[2] = s.n[2];
            q.phi = t3 * t;
            q.dphi = -8.0 * t3 * inv_rho2;
            q.r = dx * q.n[0] + dy * q.n[1] + dz * q.n[2];
            q.inv_residual_sq = sigma_r > 0.0 ? inv_rho2 / (sigma_r * sigma_r) : 0.0;
            q.h = s.h;
            if (!near_enough && d2 <= domain_scale2 * double(s.h) * s.h) near_enough = true;
            nb.push_back(q);
        }
        return near_enough && static_cast<int>(nb.size()) >= params.min_neighbors;
    }

    bool Fit(const std::vector<Neighbour>& nb, RimlsEvaluation& out) const {
        const double inv_sigma_n2 = 1.0 / (params.sigma_n * params.sigma_n);
        double f = 0.0;
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        Eigen::Vector3d g_unit = Eigen::Vector3d::Zero();
        out.min_residual_weight = 1.0;
        out.min_normal_weight = 1.0;
        double nearest = std::numeric_limits<double>::infinity();
        for (const Neighbour& q : nb)
            nearest = std::min(nearest,
                               (q.d[0] * q.d[0] + q.d[1] * q.d[1] + q.d[2] * q.d[2]) / (q.h * q.h));
        out.nearest_sample_h = std::sqrt(nearest);
        int pass = 0;
        double sw = 0.0, swh = 0.0;
        while (pass < params.max_fitting_iterations) {
            const bool weighted = pass > 0;
            double sf = 0.0;
            sw = 0.0, swh = 0.0;
            Eigen::Vector3d sn = Eigen::Vector3d::Zero(), sgw = Eigen::Vector3d::Zero(),
                            sgf = Eigen::Vector3d::Zero();
            double max_er = 0.0, max_en = 0.0;
            for (const Neighbour& q : nb) {
                double a = 1.0;
                if (weighted) {
                    const double ex = q.n[0] - g_unit.x(), ey = q.n[1] - g_unit.y(),
                                 ez = q.n[2] - g_unit.z();
                    const double en = (ex * ex + ey * ey + ez * ez) * inv_sigma_n2;
                    const double res = q.r - f;
                    const double er = res * res * q.inv_residual_sq;
                    a = std::exp(-(en + er));
                    max_en = std::max(max_en, en);
                    max_er = std::max(max_er, er);
                }
                const double w = a * q.phi;
                const double wd = a * q.dphi;
                sw += w;
                swh += w * q.h;
                sf += w * q.r;
                sn += w * Eigen::Vector3d(q.n[0], q.n[1], q.n[2]);
                const Eigen::Vector3d d(q.d[0], q.d[1], q.d[2]);
                sgw += wd * d;
                sgf += (wd * q.r) * d;
            }
            if (!(sw > 0.0)) return false;
            const Eigen::Vector3d g_prev = g;
            f = sf / sw;
            g = (sn + sgf - f * sgw) / sw;
            ++pass;
            if (weighted) {
                out.min_residual_weight = std::exp(-max_er);
                out.min_normal_weight = std::exp(-max_en);
            }
            if ((g - g_prev).squaredNorm() <= kGradientChangeSq) break;
            // The normal weight compares unit vectors: the raw gradient shrinks near the border
            // of the data, which would otherwise sharpen the weight there.
            const double gn = g.norm();
            g_unit = gn > 0.0 ? Eigen::Vector3d(g / gn) : g;
        }
        out.value = f;
        out.gradient = g;
        out.iterations = pass;
        out.neighbors = static_cast<int>(nb.size());
        out.local_h = swh / sw;
        return std::isfinite(f) && g.allFinite();
    }

    bool Evaluate(const Eigen::Vector3d& x, RimlsEvaluation& out) const {
        thread_local std::vector<Neighbour> nb;
        if (!x.allFinite()) return false;
        if (!Gather(x - origin, nb)) return false;
        return Fit(nb, out);
    }
};

RimlsField::RimlsField(const PointCloud& oriented, const RimlsParams& params)
    : RimlsField(oriented, params, detail::KNearest{}) {}

RimlsField::RimlsField(const PointCloud& oriented, const RimlsParams& params,
                       const detail::KNearest& neighbours)
    : impl_(std::make_unique<Impl>()) {
    params.Validate();
    Impl& m = *impl_;
    m.params = params;
    const std::size_t n = oriented.size();
    const std::size_t min_points = std::max<std::size_t>(2, params.min_neighbors);
    if (n < min_points)
        throw InputError("recon.rimls: the cloud needs at least " + Str(min_points) +
                         " points, got " + Str(n));
    if (!oriented.has_normals())
        throw InputError("recon.rimls: oriented normals are required, got " +
                         Str(oriented.normals.size()) + " normals for " + Str(n) + " points");
    const Aabb box = BoundsOf(oriented.points);
    if (!box.min.allFinite() || !box.max.allFinite())
        throw InputError("recon.rimls: non-finite point coordinates, got bounds min " +
                         Str(box.min.transpose()) + " max " + Str(box.max.transpose()));
    m.origin = 0.5 * (box.min.cast<double>() + box.max.cast<double>());
    m.bounds = box;

    std::vector<Eigen::Vector3f> local(n);
    std::vector<Eigen::Vector3f> unit_normals(n);
    for (std::size_t i = 0; i < n; ++i) {
        local[i] = (oriented.points[i].cast<double>() - m.origin).cast<float>();
        const double len = oriented.normals[i].cast<double>().norm();
        if (!(len > 1e-6) || !std::isfinite(len))
            throw InputError("recon.rimls: normal " + Str(i) +
                             " is zero or non-finite, got length " + Str(len));
        unit_normals[i] = (oriented.normals[i].cast<double>() / len).cast<float>();
    }

    // h_i = 2 sqrt(d_k^2 / k) over the k nearest samples counting the sample itself (MeshLab).
    const int k = static_cast<int>(std::min<std::size_t>(params.density_k, n));
    const bool reuse = neighbours.k >= k && neighbours.indices.size() == n * neighbours.k;
    const detail::KNearest own = reuse ? detail::KNearest{} : detail::FindKNearest(local, k);
    const detail::KNearest& knn = reuse ? neighbours : own;
    std::vector<double> h(n);
    double spacing_sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        h[i] = 2.0 * std::sqrt(double(LocalSqDist(local, knn, i, k - 1)) / k);
        spacing_sum += std::sqrt(double(LocalSqDist(local, knn, i, 1)));
    }
    m.mean_spacing = spacing_sum / double(n);
    // Two order statistics in linear time; a full sort of h is serial and O(n log n).
    std::vector<double> ranked_h = h;
    auto percentile = [&](double pct) {
        const auto idx = static_cast<std::size_t>(std::lround(pct / 100.0 * double(n - 1)));
        const auto nth = ranked_h.begin() + static_cast<std::ptrdiff_t>(std::min(idx, n - 1));
        std::nth_element(ranked_h.begin(), nth, ranked_h.end());
        return *nth;
    };
    const double h_lo = percentile(params.h_clamp_low_percentile);
    const double h_hi = percentile(params.h_clamp_high_percentile);
    if (!(h_hi > 0.0))
        throw InputError(
            "recon.rimls: the samples coincide (h at the upper percentile is 0), got " + Str(h_hi));
    double h_sum = 0.0;
    for (double& hi : h) {
        hi = std::clamp(hi, std::max(h_lo, 1e-3 * h_hi), h_hi);
        h_sum += hi;
    }
    m.mean_h = h_sum / double(n);
    m.rho_max = params.filter_scale * h_hi;

    m.grid = detail::PointGrid(local, m.rho_max, Eigen::Vector3d::Zero());
    const auto& order = m.grid.order();
    m.samples.resize(n);
    for (std::size_t s = 0; s < n; ++s) {
        const std::uint32_t i = order[s];
        Sample& out = m.samples[s];
        for (int d = 0; d < 3; ++d) out.p[d] = local[i][d], out.n[d] = unit_normals[i][d];
        const double rho = params.filter_scale * h[i];
        out.rho2 = static_cast<float>(rho * rho);
        out.h = static_cast<float>(h[i]);
    }
}

RimlsField::~RimlsField() = default;
RimlsField::RimlsField(RimlsField&&) noexcept = default;
RimlsField& RimlsField::operator=(RimlsField&&) noexcept = default;

bool RimlsField::Evaluate(const Eigen::Vector3d& x, double& value,
                          Eigen::Vector3d* gradient) const {
    RimlsEvaluation e;
    if (!impl_->Evaluate(x, e)) return false;
    value = e.value;
    if (gradient) *gradient = e.gradient;
    return true;
}

bool RimlsField::EvaluateDetailed(const Eigen::Vector3d& x, RimlsEvaluation& out) const {
    return impl_->Evaluate(x, out);
}

bool RimlsField::Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const {
    Eigen::Vector3d y = x;
    RimlsEvaluation e;
    for (int step = 0;; ++step) {
        if (!impl_->Evaluate(y, e)) return false;
        const double g2 = e.gradient.squaredNorm();
        if (!(g2 > 0.0)) return false;  // no direction to move along
        if (std::abs(e.value) <= impl_->params.projection_threshold * e.local_h ||
            step == impl_->params.max_projection_iterations)
            break;
        // Newton step; where |grad f| is small (data borders) its length is capped at the local h
        // so that the walk cannot jump out of the domain.
        Eigen::Vector3d delta = (e.value / g2) * e.gradient;
        const double len = delta.norm();
        if (len > e.local_h) delta *= e.local_h / len;
        y -= delta;
    }
    x = y;
    if (normal) *normal = e.gradient.normalized();
    return true;
}

void RimlsField::SupportBalls(std::vector<Eigen::Vector3f>& centres,
                              std::vector<float>& radii) const {
    const auto& samples = impl_->samples;
    centres.resize(samples.size());
    radii.resize(samples.size());
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, samples.size(), 4096),
        [&](const tbb::blocked_range<std::size_t>& range) {
            for (std::size_t s = range.begin(); s != range.end(); ++s) {
                const Sample& q = samples[s];
                centres[s] =
                    (impl_->origin + Eigen::Vector3d(q.p[0], q.p[1], q.p[2])).cast<float>();
                radii[s] = std::sqrt(q.rho2);
            }
        });
}

std::size_t RimlsField::size() const { return impl_->samples.size(); }
double RimlsField::mean_spacing() const { return impl_->mean_spacing; }
double RimlsField::mean_h() const { return impl_->mean_h; }
double RimlsField::max_support_radius() const { return impl_->rho_max; }
const Aabb& RimlsField::sample_bounds() const { return impl_->bounds; }
const RimlsParams& RimlsField::params() const { return impl_->params; }

}  // namespace pipewall
