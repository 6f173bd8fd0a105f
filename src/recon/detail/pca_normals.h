#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <queue>
#include <sstream>
#include <tuple>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/recon/normals.h"
#include "pipewall/types.h"
#include "core/knn.h"

namespace pipewall::detail {

/// Fits an unoriented unit normal to every point: the least-variance direction of its k nearest
/// neighbours (unweighted PCA, the point itself included). Where the neighbours give no plane
/// (coincident points), `fallback(i)` is used; a zero fallback becomes +y. Deterministic whatever
/// the thread count. `fallback` must be callable from several threads at once. When
/// `plane_distances` is given it receives each point's distance to its neighbourhood's plane
/// (through the neighbours' centroid, along the fitted normal; 0 where the fallback was used).
template <class Fallback>
std::vector<Eigen::Vector3f> FitPcaNormals(const std::vector<Eigen::Vector3f>& points,
                                           const KNearest& knn, Fallback&& fallback,
                                           std::vector<float>* plane_distances = nullptr) {
    const std::size_t n = points.size();
    std::vector<Eigen::Vector3f> normals(n, Eigen::Vector3f::Zero());
    if (plane_distances) plane_distances->assign(n, 0.0f);
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                const std::uint32_t* row = knn.Row(i);
                // Centre on the point itself in double: pipe-frame coordinates are
                // hundreds of mm.
                const Eigen::Vector3d base = points[i].cast<double>();
                Eigen::Vector3d mean = Eigen::Vector3d::Zero();
                for (int j = 0; j < knn.k; ++j) mean += points[row[j]].cast<double>() - base;
                mean /= knn.k;
                Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
                for (int j = 0; j < knn.k; ++j) {
                    const Eigen::Vector3d d = points[row[j]].cast<double>() - base - mean;
                    cov += d * d.transpose();
                }
                Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
                Eigen::Vector3d normal = eig.eigenvectors().col(0);
                if (!(eig.eigenvalues()(1) > 0.0) || !normal.allFinite()) {
                    normal = fallback(i);
                } else if (plane_distances) {
                    (*plane_distances)[i] = static_cast<float>(std::abs(normal.dot(mean)));
                }
                if (normal.squaredNorm() == 0.0) normal = Eigen::Vector3d::UnitY();
                normals[i] = normal.normalized().cast<float>();
            }
        });
    return normals;
}

/// Orients `cloud.normals` (renormalising them) by a prior: `prior(i)` is a unit direction (or
/// zero) the normal of point i should agree with. A normal with |n · prior| >= `unsure_threshold`
/// takes the prior's sign; the others ("unsure") copy their sign from already oriented k-NN
/// neighbours, strongest |n_i · n_j| link first (Hoppe et al. 1992 style propagation seeded by the
/// confident normals); unsure normals in a k-NN component without a confident one fall back on
/// the prior's sign. Deterministic (ties break on indices). Throws InputError for a zero or
/// non-finite normal.
template <class Prior>
NormalsReport OrientByPrior(PointCloud& cloud, double unsure_threshold, const KNearest& knn,
                            Prior&& prior) {
    const std::size_t n = cloud.size();
    NormalsReport report;
    report.points = n;

    std::vector<char> oriented(n, 0);
    std::vector<std::uint32_t> unsure;
    for (std::size_t i = 0; i < n; ++i) {
        Eigen::Vector3f& ni = cloud.normals[i];
        const float len = ni.norm();
        if (!(len > 1e-6f) || !std::isfinite(len)) {
            std::ostringstream message;
            message << "recon.normals: normal " << i << " is zero or non-finite, got length "
                    << len;
            throw InputError(message.str());
        }
        ni /= len;
        const double c = ni.cast<double>().dot(prior(i));
        if (std::abs(c) >= unsure_threshold) {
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

    // Strongest link first: a normal copies its sign from the best aligned neighbour that is
    // already oriented. Ties break on indices, so the order is deterministic.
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
        if (cloud.normals[v].cast<double>().dot(prior(v)) < 0.0) {
            cloud.normals[v] = -cloud.normals[v];
            ++report.flipped;
        }
        ++report.unresolved;
    }
    return report;
}

}  // namespace pipewall::detail
