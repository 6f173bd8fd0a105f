#include "pipewall/recon/wall_points.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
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

// Every point's radius, sorted by bin and then by radius: bin b holds [begin[b], begin[b + 1]).
struct BinnedRadii {
    std::vector<Entry> entries;
    std::vector<std::size_t> begin;

    std::size_t Bins() const { return begin.size() - 1; }
    bool Occupied(std::size_t b) const { return begin[b + 1] > begin[b]; }
    double Radius(std::size_t k) const { return double(entries[k].r); }

    // The middle of the densest window of radii of width `window` in [first, last), among those
    // within [low, high]; `last` when none is.
    std::size_t Densest(std::size_t first, std::size_t last, double low, double high,
                        double window) const {
        std::size_t best = last, best_count = 0;
        for (std::size_t a = first, z = first; a < last; ++a) {
            if (Radius(a) < low || Radius(a) > high) continue;
            z = std::max(z, a);
            while (z < last && Radius(z) - Radius(a) <= window && Radius(z) <= high) ++z;
            if (z - a > best_count) {
                best_count = z - a;
                best = a + (z - a) / 2;
            }
        }
        return best;
    }
};

struct AxialRange {
    double min;
    double max;
};

// The axial extent of the points that can fall in a bin: finite ones off the axis, where theta
// is defined.
AxialRange BinnedAxialRange(const PointCloud& cloud) {
    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
    for (const auto& p : cloud.points)
        if (p.allFinite() && (p.y() != 0.0f || p.z() != 0.0f)) {
            x_min = std::min(x_min, double(p.x()));
            x_max = std::max(x_max, double(p.x()));
        }
    if (!(x_min <= x_max))
        throw InputError("recon.walls: no finite point off the axis, got " + Str(cloud.size()) +
                         " points");
    return {x_min, x_max};
}

BinGrid MakeBinGrid(const AxialRange& x, const WallClassifyParams& params) {
    BinGrid g;
    g.nt = std::max(1, static_cast<int>(std::lround(360.0 / params.bin_angle_deg)));
    const double nx_real = std::floor((x.max - x.min) / params.bin_length) + 1.0;
    if (nx_real * g.nt > double(kMaxBins))
        throw InputError(
            "recon.walls: the cloud spans too many bins along x (crop it first), got x from " +
            Str(x.min) + " to " + Str(x.max) + " mm");
    g.nx = static_cast<int>(nx_real);
    return g;
}

BinnedRadii SortIntoBins(const PointCloud& cloud, const BinGrid& g, double x_min,
                         double bin_length) {
    const std::size_t n = cloud.size();
    const std::size_t bins = static_cast<std::size_t>(g.nx) * g.nt;
    constexpr std::uint32_t kNoBin = std::numeric_limits<std::uint32_t>::max();
    BinnedRadii binned;
    std::vector<Entry>& entries = binned.entries;
    entries.resize(n);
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
                const int ix = std::min(g.nx - 1, static_cast<int>((p.x() - x_min) / bin_length));
                const int it = std::min(g.nt - 1, static_cast<int>(theta / kTwoPi * g.nt));
                e.bin = static_cast<std::uint32_t>(g.Index(ix, it));
            }
        });
    tbb::parallel_sort(entries.begin(), entries.end());
    binned.begin.assign(bins + 1, 0);
    std::size_t k = 0;
    for (std::size_t b = 0; b <= bins; ++b) {
        while (k < n && entries[k].bin < b) ++k;
        binned.begin[b] = k;
    }
    return binned;
}

// Each bin's own split: the middle of its widest gap with enough points on both sides; NaN where
// that gap is narrower than min_gap.
std::vector<double> OwnSplits(const BinnedRadii& binned, const WallClassifyParams& params) {
    std::vector<double> own(binned.Bins(), kNaN);
    tbb::parallel_for(std::size_t{0}, binned.Bins(), [&](std::size_t b) {
        const std::size_t lo = binned.begin[b], hi = binned.begin[b + 1], count = hi - lo;
        const std::size_t side = std::max<std::size_t>(params.min_points, count / 20);
        if (count < 2 * side) return;
        double best = 0.0;
        for (std::size_t k = lo + side; k + side <= hi; ++k) {
            const double gap = binned.Radius(k) - binned.Radius(k - 1);
            if (gap > best) {
                best = gap;
                own[b] = 0.5 * (binned.Radius(k) + binned.Radius(k - 1));
            }
        }
        if (best < params.min_gap) own[b] = kNaN;
    });
    return own;
}

// The neighbourhood median is the reference a bin's split must agree with; it also carries the
// split into bins where one wall is missing.
std::vector<double> ReferenceSplits(const BinGrid& g, const std::vector<double>& own,
                                    const WallClassifyParams& params, std::size_t occupied_bins) {
    std::vector<double> reference = WindowMedian(g, own, params.neighborhood_bins);
    if (std::none_of(reference.begin(), reference.end(), [](double v) { return std::isfinite(v); }))
        throw InputError("recon.walls: no bin shows both walls separated by min_gap " +
                         Str(params.min_gap) + " mm, got " + Str(occupied_bins) + " occupied bins");
    FillByPropagation(g, reference);
    return reference;
}

// Per bin: the final split, the first point beyond it, whether the split came from the
// neighbourhood, and each wall's own level in the bin.
struct BinSplits {
    std::vector<double> split;
    std::vector<std::size_t> first_outer;
    std::array<std::vector<double>, 2> own_level;  // [inner, outer]
    std::vector<char> borrowed;
};

// Where the reference falls among one wall's radii, with points on both of its sides: the first
// index of the bin's gap of at least min_gap (min_points on each side) nearest to the reference,
// if any. A pit deeper than half the wall reaches past the neighbourhood's split, and its flanks
// fill every radius from the wall to the pit bottom, so no gap holds the reference there; the
// gap to the other wall is the nearest. Debris beyond a wall's gap lies at least that wall's
// half-thickness farther from the reference.
std::optional<std::size_t> NearestWideGap(const BinnedRadii& binned, std::size_t lo, std::size_t hi,
                                          double reference, double min_gap, int min_points) {
    std::optional<std::size_t> nearest;
    double nearest_distance = kInf;
    const auto side = static_cast<std::size_t>(min_points);
    for (std::size_t k = lo + side; k + side <= hi; ++k) {
        const double below = binned.Radius(k - 1), above = binned.Radius(k);
        if (above - below < min_gap) continue;
        const double distance = std::max({0.0, below - reference, reference - above});
        if (distance < nearest_distance) {
            nearest_distance = distance;
            nearest = k;
        }
    }
    return nearest;
}

// The final split is the middle of the bin's gap that holds the reference, else of the wide gap
// nearest to it where the reference falls within one wall (NearestWideGap), else the reference.
// Each wall's own level in the bin is its densest radial window: not its median, which a debris
// cluster outnumbering the wall in the bin would take.
BinSplits SplitBins(const BinnedRadii& binned, const std::vector<double>& own,
                    const std::vector<double>& reference, const WallClassifyParams& params,
                    double window) {
    const std::size_t bins = binned.Bins();
    BinSplits s;
    s.split.assign(bins, kNaN);
    s.first_outer.assign(bins, 0);
    s.own_level = {std::vector<double>(bins, kNaN), std::vector<double>(bins, kNaN)};
    s.borrowed.assign(bins, 0);
    tbb::parallel_for(std::size_t{0}, bins, [&](std::size_t b) {
        const std::size_t lo = binned.begin[b], hi = binned.begin[b + 1];
        if (lo == hi) return;
        const double ref = reference[b];
        std::size_t k = lo;
        while (k < hi && binned.Radius(k) < ref) ++k;
        const auto wide_gap_below = [&](std::size_t at) {
            return at > lo && at < hi &&
                   binned.Radius(at) - binned.Radius(at - 1) >= params.min_gap;
        };
        if (k > lo && k < hi && !wide_gap_below(k))
            k = NearestWideGap(binned, lo, hi, ref, params.min_gap, params.min_points).value_or(k);
        double split = ref;
        if (wide_gap_below(k)) split = 0.5 * (binned.Radius(k) + binned.Radius(k - 1));
        s.split[b] = split;
        s.first_outer[b] = k;
        s.borrowed[b] = !(std::isfinite(own[b]) && std::abs(own[b] - split) < 1e-9);
        if (static_cast<int>(k - lo) >= params.min_points)
            s.own_level[0][b] = binned.Radius(binned.Densest(lo, k, -kInf, kInf, window));
        if (static_cast<int>(hi - k) >= params.min_points)
            s.own_level[1][b] = binned.Radius(binned.Densest(k, hi, -kInf, kInf, window));
    });
    return s;
}

struct LevelAndCut {
    double level;
    double cut;  // no cut: -inf for the inner wall, +inf for the outer
};

// One wall's side [first, last) of a bin, wall w (0 inner, 1 outer), whose own level and
// neighbourhood median level are given. Where the own level lies on the wall's open side of the
// median (debris hovers in the bore or outside the pipe; pits go into the material), the level is
// the densest window near the median. Seen from the level toward the open side, what lies beyond
// an empty radial gap is cut off however many points it holds (RIMLS would mesh it into the wall).
LevelAndCut SettleWallInBin(const BinnedRadii& binned, std::size_t first, std::size_t last, int w,
                            double median, double own_level, double window, double cluster_gap) {
    const double no_cut = w == 0 ? -kInf : kInf;
    if (!std::isfinite(median) || first == last) return {median, no_cut};
    const double open = w == 0 ? -1.0 : 1.0;  // the open side's sign of r - level
    double chosen = own_level;
    std::size_t at = last;
    if (std::isfinite(own_level) && open * (own_level - median) <= window) {
        at = binned.Densest(first, last, -kInf, kInf, window);
    } else {
        at = binned.Densest(first, last, median - window, median + window, window);
        chosen = at < last ? binned.Radius(at) : median;
    }
    if (at == last) return {chosen, no_cut};
    if (w == 0) {
        for (std::size_t j = at; j > first; --j)
            if (binned.Radius(j) - binned.Radius(j - 1) >= cluster_gap)
                return {chosen, 0.5 * (binned.Radius(j) + binned.Radius(j - 1))};
    } else {
        for (std::size_t j = at + 1; j < last; ++j)
            if (binned.Radius(j) - binned.Radius(j - 1) >= cluster_gap)
                return {chosen, 0.5 * (binned.Radius(j) + binned.Radius(j - 1))};
    }
    return {chosen, no_cut};
}

// Each wall's level per bin and the radii beyond which its open side is cut off.
struct WallLevels {
    std::array<std::vector<double>, 2> level;  // [inner, outer]
    std::vector<double> bore_cut;
    std::vector<double> outside_cut;
};

// A wall's level is continuous from bin to bin, a debris cluster's is not: each bin's level is
// checked against its neighbourhood's median level (SettleWallInBin).
WallLevels SettleWallLevels(const BinGrid& g, const BinnedRadii& binned, const BinSplits& splits,
                            const WallClassifyParams& params, double window) {
    const std::size_t bins = binned.Bins();
    WallLevels levels;
    for (int w = 0; w < 2; ++w) {
        std::vector<double> neighbourhood =
            WindowMedian(g, splits.own_level[w], params.neighborhood_bins);
        FillByPropagation(g, neighbourhood);
        levels.level[w] = std::move(neighbourhood);
    }
    levels.bore_cut.assign(bins, -kInf);
    levels.outside_cut.assign(bins, kInf);
    tbb::parallel_for(std::size_t{0}, bins, [&](std::size_t b) {
        const std::size_t lo = binned.begin[b], k = splits.first_outer[b], hi = binned.begin[b + 1];
        if (lo == hi) return;
        for (int w = 0; w < 2; ++w) {
            const std::size_t first = w == 0 ? lo : k, last = w == 0 ? k : hi;
            const LevelAndCut settled =
                SettleWallInBin(binned, first, last, w, levels.level[w][b], splits.own_level[w][b],
                                window, params.cluster_gap);
            std::vector<double>& cut = w == 0 ? levels.bore_cut : levels.outside_cut;
            levels.level[w][b] = settled.level;
            cut[b] = settled.cut;
        }
    });
    return levels;
}

// Labels by side of the split, outliers by distance to their wall's level; points in no bin
// stay unknown.
std::vector<Wall> LabelPoints(const BinnedRadii& binned, const BinSplits& splits,
                              const WallLevels& levels, double outlier_distance) {
    std::vector<Wall> labels(binned.entries.size(), Wall::kUnknown);
    for (std::size_t b = 0; b < binned.Bins(); ++b) {
        for (std::size_t k = binned.begin[b]; k < binned.begin[b + 1]; ++k) {
            const double r = binned.Radius(k);
            const bool inner = r < splits.split[b];
            const double m = inner ? levels.level[0][b] : levels.level[1][b];
            Wall label = inner ? Wall::kInner : Wall::kOuter;
            if (!std::isfinite(m) || std::abs(r - m) > outlier_distance || r < levels.bore_cut[b] ||
                r > levels.outside_cut[b])
                label = Wall::kUnknown;
            labels[binned.entries[k].index] = label;
        }
    }
    return labels;
}

void CountLabels(WallLabels& result) {
    for (Wall w : result.labels) {
        if (w == Wall::kInner)
            ++result.inner_count;
        else if (w == Wall::kOuter)
            ++result.outer_count;
        else
            ++result.unknown_count;
    }
}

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
    if (cloud.size() == 0) throw InputError("recon.walls: the cloud is empty, got 0 points");

    const AxialRange x = BinnedAxialRange(cloud);
    const BinGrid g = MakeBinGrid(x, params);
    const BinnedRadii binned = SortIntoBins(cloud, g, x.min, params.bin_length);

    WallLabels result;
    const std::vector<double> own = OwnSplits(binned, params);
    for (std::size_t b = 0; b < binned.Bins(); ++b) result.occupied_bins += binned.Occupied(b);
    const std::vector<double> reference = ReferenceSplits(g, own, params, result.occupied_bins);

    const double window = 2.0 * params.cluster_gap;
    const BinSplits splits = SplitBins(binned, own, reference, params, window);
    for (std::size_t b = 0; b < binned.Bins(); ++b)
        result.borrowed_split_bins += binned.Occupied(b) && splits.borrowed[b];

    const WallLevels levels = SettleWallLevels(g, binned, splits, params, window);
    result.labels = LabelPoints(binned, splits, levels, params.outlier_distance);
    CountLabels(result);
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
