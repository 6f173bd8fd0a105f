#include "pipewall/recon/wall_points.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "pipewall/error.h"
#include "recon/detail/str.h"

namespace pipewall {

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// More bins than this means the cloud was not cropped to the pipe (a far outlier along x).
constexpr std::size_t kMaxBins = 50'000'000;

using detail::Str;

// A (x, theta) grid of per-bin values; theta wraps, x does not.
struct BinGrid {
    int nx = 0;
    int nt = 0;
    std::size_t Index(int ix, int it) const {
        return static_cast<std::size_t>(ix) * nt + static_cast<std::size_t>(((it % nt) + nt) % nt);
    }
};

double MedianOf(std::vector<double>& v) {
    const std::size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + mid, v.end());
    double m = v[mid];
    if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
    return m;
}

// Median of the finite values in the (2w+1)^2 window around every bin; NaN where none.
std::vector<double> WindowMedian(const BinGrid& g, const std::vector<double>& values, int w) {
    std::vector<double> out(values.size(), kNaN);
    const int wt = std::min(w, (g.nt - 1) / 2);  // never count a wrapped bin twice
    tbb::parallel_for(0, g.nx, [&](int ix) {
        std::vector<double> window;
        for (int it = 0; it < g.nt; ++it) {
            window.clear();
            for (int jx = std::max(0, ix - w); jx <= std::min(g.nx - 1, ix + w); ++jx)
                for (int jt = it - wt; jt <= it + wt; ++jt) {
                    const double v = values[g.Index(jx, jt)];
                    if (std::isfinite(v)) window.push_back(v);
                }
            if (!window.empty()) out[g.Index(ix, it)] = MedianOf(window);
        }
    });
    return out;
}

// Fills NaN bins from their filled 8-neighbours, ring by ring, until nothing changes.
void FillByPropagation(const BinGrid& g, std::vector<double>& values) {
    const int wt = std::min(1, (g.nt - 1) / 2);
    for (bool changed = true; changed;) {
        changed = false;
        const std::vector<double> prev = values;
        std::vector<double> window;
        for (int ix = 0; ix < g.nx; ++ix)
            for (int it = 0; it < g.nt; ++it) {
                double& v = values[g.Index(ix, it)];
                if (std::isfinite(v)) continue;
                window.clear();
                for (int jx = std::max(0, ix - 1); jx <= std::min(g.nx - 1, ix + 1); ++jx)
                    for (int jt = it - wt; jt <= it + wt; ++jt) {
                        const double u = prev[g.Index(jx, jt)];
                        if (std::isfinite(u)) window.push_back(u);
                    }
                if (!window.empty()) {
                    v = MedianOf(window);
                    changed = true;
                }
            }
    }
}

struct Entry {
    std::uint32_t bin;
    float r;
    std::uint32_t index;
    bool operator<(const Entry& o) const {
        if (bin != o.bin) return bin < o.bin;
        if (r != o.r) return r < o.r;
        return index < o.index;
    }
};

}  // namespace

void WallClassifyParams::Validate() const {
    auto fail = [](const std::string& what, double got) {
        throw ConfigError("recon.walls: " + what + ", got " + Str(got));
    };
    if (!(bin_length > 0.0) || !std::isfinite(bin_length))
        fail("bin_length must be > 0", bin_length);
    if (!(bin_angle_deg > 0.0 && bin_angle_deg <= 90.0))
        fail("bin_angle_deg must be in (0, 90]", bin_angle_deg);
    if (!(min_gap > 0.0) || !std::isfinite(min_gap)) fail("min_gap must be > 0", min_gap);
    if (min_points < 1) fail("min_points must be >= 1", min_points);
    if (neighborhood_bins < 1) fail("neighborhood_bins must be >= 1", neighborhood_bins);
    if (!(cluster_gap > 0.0) || !std::isfinite(cluster_gap))
        fail("cluster_gap must be > 0", cluster_gap);
    if (!(outlier_distance > 0.0) || !std::isfinite(outlier_distance))
        fail("outlier_distance must be > 0", outlier_distance);
}

WallLabels ClassifyWallPoints(const PointCloud& cloud, const WallClassifyParams& params) {
    params.Validate();
    const std::size_t n = cloud.size();
    if (n == 0) throw InputError("recon.walls: the cloud is empty, got 0 points");

    WallLabels result;
    result.labels.assign(n, Wall::kUnknown);

    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
    for (const auto& p : cloud.points)
        if (p.allFinite() && (p.y() != 0.0f || p.z() != 0.0f)) {
            x_min = std::min(x_min, double(p.x()));
            x_max = std::max(x_max, double(p.x()));
        }
    if (!(x_min <= x_max))
        throw InputError("recon.walls: no finite point off the axis, got " + Str(n) + " points");

    BinGrid g;
    g.nt = std::max(1, static_cast<int>(std::lround(360.0 / params.bin_angle_deg)));
    const double nx_real = std::floor((x_max - x_min) / params.bin_length) + 1.0;
    if (nx_real * g.nt > double(kMaxBins))
        throw InputError(
            "recon.walls: the cloud spans too many bins along x (crop it first), got x from " +
            Str(x_min) + " to " + Str(x_max) + " mm");
    g.nx = static_cast<int>(nx_real);
    const std::size_t bins = static_cast<std::size_t>(g.nx) * g.nt;

    constexpr std::uint32_t kNoBin = std::numeric_limits<std::uint32_t>::max();
    std::vector<Entry> entries(n);
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                const auto& p = cloud.points[i];
                const double rad = std::hypot(double(p.y()), double(p.z()));
                Entry& e = entries[i];
                e.index = static_cast<std::uint32_t>(i);
                e.r = static_cast<float>(rad);
                e.bin = kNoBin;
                if (!p.allFinite() || !(rad > 0.0)) continue;
                double theta = std::atan2(double(p.z()), double(p.y()));
                if (theta < 0.0) theta += kTwoPi;
                const int ix =
                    std::min(g.nx - 1, static_cast<int>((p.x() - x_min) / params.bin_length));
                const int it = std::min(g.nt - 1, static_cast<int>(theta / kTwoPi * g.nt));
                e.bin = static_cast<std::uint32_t>(g.Index(ix, it));
            }
        });
    tbb::parallel_sort(entries.begin(), entries.end());
    std::vector<std::size_t> begin(bins + 1, 0);
    {
        std::size_t k = 0;
        for (std::size_t b = 0; b <= bins; ++b) {
            while (k < n && entries[k].bin < b) ++k;
            begin[b] = k;
        }
    }
    auto radius = [&](std::size_t k) { return double(entries[k].r); };

    // Pass 1: each bin's own split = middle of its widest gap with enough points on both sides.
    std::vector<double> own(bins, kNaN);
    tbb::parallel_for(std::size_t{0}, bins, [&](std::size_t b) {
        const std::size_t lo = begin[b], hi = begin[b + 1], count = hi - lo;
        const std::size_t side = std::max<std::size_t>(params.min_points, count / 20);
        if (count < 2 * side) return;
        double best = 0.0;
        for (std::size_t k = lo + side; k + side <= hi; ++k) {
            const double gap = radius(k) - radius(k - 1);
            if (gap > best) {
                best = gap;
                own[b] = 0.5 * (radius(k) + radius(k - 1));
            }
        }
        if (best < params.min_gap) own[b] = kNaN;
    });
    for (std::size_t b = 0; b < bins; ++b) result.occupied_bins += begin[b + 1] > begin[b];

    // Pass 2: the neighbourhood median is the reference a bin's split must agree with; it also
    // carries the split into bins where one wall is missing.
    std::vector<double> reference = WindowMedian(g, own, params.neighborhood_bins);
    if (std::none_of(reference.begin(), reference.end(), [](double v) { return std::isfinite(v); }))
        throw InputError("recon.walls: no bin shows both walls separated by min_gap " +
                         Str(params.min_gap) + " mm, got " + Str(result.occupied_bins) +
                         " occupied bins");
    FillByPropagation(g, reference);

    // Pass 3: final split = middle of the bin's gap that holds the reference, else the reference;
    // and each wall's own level in the bin, its densest radial window: not its median, which a
    // debris cluster outnumbering the wall in the bin would take.
    std::vector<double> split(bins, kNaN);
    std::vector<std::size_t> first_outer(bins, 0);
    std::array<std::vector<double>, 2> own_level{std::vector<double>(bins, kNaN),
                                                 std::vector<double>(bins, kNaN)};
    std::vector<char> borrowed(bins, 0);
    const double window = 2.0 * params.cluster_gap;
    // The middle of the densest window of radii of width `window` in [first, last), among those
    // within [low, high].
    const auto densest = [&](std::size_t first, std::size_t last, double low, double high) {
        std::size_t best = last, best_count = 0;
        for (std::size_t a = first, z = first; a < last; ++a) {
            if (radius(a) < low || radius(a) > high) continue;
            z = std::max(z, a);
            while (z < last && radius(z) - radius(a) <= window && radius(z) <= high) ++z;
            if (z - a > best_count) {
                best_count = z - a;
                best = a + (z - a) / 2;
            }
        }
        return best;
    };
    tbb::parallel_for(std::size_t{0}, bins, [&](std::size_t b) {
        const std::size_t lo = begin[b], hi = begin[b + 1];
        if (lo == hi) return;
        const double ref = reference[b];
        std::size_t k = lo;
        while (k < hi && radius(k) < ref) ++k;
        double s = ref;
        if (k > lo && k < hi && radius(k) - radius(k - 1) >= params.min_gap)
            s = 0.5 * (radius(k) + radius(k - 1));
        split[b] = s;
        first_outer[b] = k;
        borrowed[b] = !(std::isfinite(own[b]) && std::abs(own[b] - s) < 1e-9);
        if (static_cast<int>(k - lo) >= params.min_points)
            own_level[0][b] = radius(densest(lo, k, -kInf, kInf));
        if (static_cast<int>(hi - k) >= params.min_points)
            own_level[1][b] = radius(densest(k, hi, -kInf, kInf));
    });
    for (std::size_t b = 0; b < bins; ++b)
        result.borrowed_split_bins += (begin[b + 1] > begin[b]) && borrowed[b];

    // Pass 4: a wall's level is continuous from bin to bin, a debris cluster's is not: where a
    // bin's own level lies on the wall's open side of its neighbourhood's median level (debris
    // hovers in the bore or outside the pipe; pits go into the material), the bin's level is its
    // densest window near that median. Then, seen from the level toward the open side, what lies
    // beyond an empty radial gap is cut off however many points it holds (RIMLS would mesh it
    // into the wall).
    std::array<std::vector<double>, 2> level;
    for (int w = 0; w < 2; ++w) {
        std::vector<double> neighbourhood = WindowMedian(g, own_level[w], params.neighborhood_bins);
        FillByPropagation(g, neighbourhood);
        level[w] = std::move(neighbourhood);
    }
    std::vector<double> bore_cut(bins, -kInf), outside_cut(bins, kInf);
    tbb::parallel_for(std::size_t{0}, bins, [&](std::size_t b) {
        const std::size_t lo = begin[b], k = first_outer[b], hi = begin[b + 1];
        if (lo == hi) return;
        for (int w = 0; w < 2; ++w) {
            const double median = level[w][b];
            const double own_b = own_level[w][b];
            const std::size_t first = w == 0 ? lo : k, last = w == 0 ? k : hi;
            if (!std::isfinite(median) || first == last) continue;
            const double open = w == 0 ? -1.0 : 1.0;  // the open side's sign of r - level
            double chosen = own_b;
            std::size_t at = last;
            if (std::isfinite(own_b) && open * (own_b - median) <= window) {
                at = densest(first, last, -kInf, kInf);
            } else {
                at = densest(first, last, median - window, median + window);
                chosen = at < last ? radius(at) : median;
            }
            level[w][b] = chosen;
            if (at == last) continue;
            if (w == 0) {
                for (std::size_t j = at; j > first; --j) {
                    if (radius(j) - radius(j - 1) >= params.cluster_gap) {
                        bore_cut[b] = 0.5 * (radius(j) + radius(j - 1));
                        break;
                    }
                }
            } else {
                for (std::size_t j = at + 1; j < last; ++j) {
                    if (radius(j) - radius(j - 1) >= params.cluster_gap) {
                        outside_cut[b] = 0.5 * (radius(j) + radius(j - 1));
                        break;
                    }
                }
            }
        }
    });
    const std::vector<double>& inner_level = level[0];
    const std::vector<double>& outer_level = level[1];

    // Pass 5: label by side, outliers by distance to their wall's level.
    for (std::size_t b = 0; b < bins; ++b) {
        for (std::size_t k = begin[b]; k < begin[b + 1]; ++k) {
            const double r = radius(k);
            const bool inner = r < split[b];
            const double m = inner ? inner_level[b] : outer_level[b];
            Wall label = inner ? Wall::kInner : Wall::kOuter;
            if (!std::isfinite(m) || std::abs(r - m) > params.outlier_distance || r < bore_cut[b] ||
                r > outside_cut[b])
                label = Wall::kUnknown;
            result.labels[entries[k].index] = label;
        }
    }
    for (Wall w : result.labels) {
        if (w == Wall::kInner)
            ++result.inner_count;
        else if (w == Wall::kOuter)
            ++result.outer_count;
        else
            ++result.unknown_count;
    }
    return result;
}

std::pair<PointCloud, PointCloud> SplitByWall(const PointCloud& cloud, const WallLabels& labels) {
    if (labels.labels.size() != cloud.size())
        throw InputError("recon.walls: one label per point is needed, got " +
                         Str(labels.labels.size()) + " labels for " + Str(cloud.size()) +
                         " points");
    std::pair<PointCloud, PointCloud> out;
    const bool normals = cloud.has_normals();
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        const Wall w = labels.labels[i];
        if (w == Wall::kUnknown) continue;
        PointCloud& dst = w == Wall::kInner ? out.first : out.second;
        dst.points.push_back(cloud.points[i]);
        if (normals) dst.normals.push_back(cloud.normals[i]);
    }
    return out;
}

}  // namespace pipewall
