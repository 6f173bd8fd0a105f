#include "pipewall/recon/normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <queue>
#include <sstream>
#include <string>
#include <tuple>

#include "pipewall/error.h"
#include "recon/detail/knn.h"

namespace pipewall {

namespace {

template <class T>
std::string Str(T v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

void CheckWall(Wall wall) {
    if (wall == Wall::kUnknown)
        throw ConfigError("recon.normals: wall must be kInner or kOuter, got kUnknown");
}

// Unit radial direction of p in the pipe frame (axis = x); zero on the axis.
Eigen::Vector3d RadialOf(const Eigen::Vector3f& p) {
    const Eigen::Vector3d e(0.0, p.y(), p.z());
    const double len = e.norm();
    return len > 0.0 ? Eigen::Vector3d(e / len) : Eigen::Vector3d::Zero();
}

NormalsReport Orient(PointCloud& cloud, Wall wall, const NormalParams& params,
                     const detail::KNearest& knn) {
    const std::size_t n = cloud.size();
    const double want = wall == Wall::kOuter ? 1.0 : -1.0;
    NormalsReport report;
    report.points = n;

    // Radial prior: confident normals take the sign the wall dictates.
    std::vector<char> oriented(n, 0);
    std::vector<std::uint32_t> unsure;
    for (std::size_t i = 0; i < n; ++i) {
        Eigen::Vector3f& ni = cloud.normals[i];
        const float len = ni.norm();
        if (!(len > 1e-6f) || !std::isfinite(len))
            throw InputError("recon.normals: normal " + Str(i) +
                             " is zero or non-finite, got length " + Str(len));
        ni /= len;
        const double c = want * ni.cast<double>().dot(RadialOf(cloud.points[i]));
        if (std::abs(c) >= params.unsure_threshold) {
            if (c < 0.0) {
                ni = -ni;
                ++report.flipped;
            }
            oriented[i] = 1;
        } else {
            unsure.push_back(static_cast<std::uint32_t>(i));
        }
    }
    report.unsure = unsure.size();
    if (unsure.empty()) return report;

    // Symmetric k-NN adjacency restricted to links touching an unsure point.
    std::vector<std::int64_t> slot(n, -1);
    for (std::size_t u = 0; u < unsure.size(); ++u) slot[unsure[u]] = static_cast<std::int64_t>(u);
    std::vector<std::vector<std::uint32_t>> adjacency(unsure.size());
    for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t* row = knn.Row(i);
        for (int j = 0; j < knn.k; ++j) {
            const std::uint32_t q = row[j];
            if (q == i) continue;
            if (slot[i] >= 0) adjacency[slot[i]].push_back(q);
            if (slot[q] >= 0) adjacency[slot[q]].push_back(static_cast<std::uint32_t>(i));
        }
    }

    // Strongest link first (Hoppe et al. 1992): a normal copies its sign from the best aligned
    // neighbour that is already oriented. Ties break on indices, so the order is deterministic.
    using Link =
        std::tuple<float, std::uint32_t, std::uint32_t>;  // |n_u . n_v|, target v, source u
    auto less = [](const Link& a, const Link& b) {
        if (std::get<0>(a) != std::get<0>(b)) return std::get<0>(a) < std::get<0>(b);
        if (std::get<1>(a) != std::get<1>(b)) return std::get<1>(a) > std::get<1>(b);
        return std::get<2>(a) > std::get<2>(b);
    };
    std::priority_queue<Link, std::vector<Link>, decltype(less)> heap(less);
    for (std::uint32_t v : unsure)
        for (std::uint32_t u : adjacency[slot[v]])
            if (oriented[u]) heap.emplace(std::abs(cloud.normals[u].dot(cloud.normals[v])), v, u);
    while (!heap.empty()) {
        const auto [weight, v, u] = heap.top();
        heap.pop();
        if (oriented[v]) continue;
        if (cloud.normals[u].dot(cloud.normals[v]) < 0.0f) {
            cloud.normals[v] = -cloud.normals[v];
            ++report.flipped;
        }
        oriented[v] = 1;
        ++report.propagated;
        for (std::uint32_t w : adjacency[slot[v]])
            if (!oriented[w]) heap.emplace(std::abs(cloud.normals[v].dot(cloud.normals[w])), w, v);
    }

    // Components without a single confident normal: the weak prior is all there is.
    for (std::uint32_t v : unsure) {
        if (oriented[v]) continue;
        if (want * cloud.normals[v].cast<double>().dot(RadialOf(cloud.points[v])) < 0.0) {
            cloud.normals[v] = -cloud.normals[v];
            ++report.flipped;
        }
        ++report.unresolved;
    }
    return report;
}

}  // namespace

void NormalParams::Validate() const {
    if (k < 3) throw ConfigError("recon.normals: k must be >= 3, got " + Str(k));
    if (!(unsure_threshold >= 0.0 && unsure_threshold < 1.0))
        throw ConfigError("recon.normals: unsure_threshold must be in [0, 1), got " +
                          Str(unsure_threshold));
}

NormalsReport EstimateWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params) {
    params.Validate();
    CheckWall(wall);
    const std::size_t n = wall_points.size();
    if (n < 3) throw InputError("recon.normals: at least 3 points are needed, got " + Str(n));
    const detail::KNearest knn = detail::FindKNearest(wall_points.points, params.k);
    wall_points.normals.assign(n, Eigen::Vector3f::Zero());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t i = r.begin(); i != r.end(); ++i) {
                              const std::uint32_t* row = knn.Row(i);
                              // Centre on the point itself in double: pipe-frame coordinates are
                              // hundreds of mm.
                              const Eigen::Vector3d base = wall_points.points[i].cast<double>();
                              Eigen::Vector3d mean = Eigen::Vector3d::Zero();
                              for (int j = 0; j < knn.k; ++j)
                                  mean += wall_points.points[row[j]].cast<double>() - base;
                              mean /= knn.k;
                              Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
                              for (int j = 0; j < knn.k; ++j) {
                                  const Eigen::Vector3d d =
                                      wall_points.points[row[j]].cast<double>() - base - mean;
                                  cov += d * d.transpose();
                              }
                              Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
                              Eigen::Vector3d normal = eig.eigenvectors().col(0);
                              // Coincident neighbours give no plane: fall back on the radial
                              // direction.
                              if (!(eig.eigenvalues()(1) > 0.0) || !normal.allFinite())
                                  normal = RadialOf(wall_points.points[i]);
                              if (normal.squaredNorm() == 0.0) normal = Eigen::Vector3d::UnitY();
                              wall_points.normals[i] = normal.normalized().cast<float>();
                          }
                      });
    return Orient(wall_points, wall, params, knn);
}

NormalsReport OrientWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params) {
    params.Validate();
    CheckWall(wall);
    if (!wall_points.has_normals())
        throw InputError("recon.normals: normals are required, got " +
                         Str(wall_points.normals.size()) + " normals for " +
                         Str(wall_points.size()) + " points");
    const detail::KNearest knn = detail::FindKNearest(wall_points.points, params.k);
    return Orient(wall_points, wall, params, knn);
}

}  // namespace pipewall
