#include "pipewall/recon/marching_cubes.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "core/timing.h"
#include "pipewall/error.h"
#include "recon/detail/mc_tables.h"
#include "recon/detail/str.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "recon.marching_cubes";

// Blocks per axis are packed into 21 bits each of a 64-bit key, sorted as (x, y, z).
constexpr int kBlockBits = 21;
constexpr std::int64_t kMaxBlocksPerAxis = std::int64_t{1} << kBlockBits;

// Bourke's tables wind triangles counter-clockwise seen from the side of the corners whose bit is
// set (f < 0); we want them facing positive f.
constexpr bool kFlipWinding = true;

enum CornerState : std::uint8_t {
    kOutside = 0,       // in no support ball: undefined without asking the field
    kMarked = 1,        // in a ball, not evaluated yet
    kDefined = 2,       // evaluated, finite value and gradient
    kUndefined = 3,     // evaluated, the field is undefined here
    kNeeded = 4,        // undefined, and a cell to polygonise uses it
    kExtrapolated = 5,  // undefined, value extrapolated from defined neighbours
};

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {
    std::int64_t q = a / b;
    return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

std::uint64_t BlockKey(std::int64_t bx, std::int64_t by, std::int64_t bz) {
    return (static_cast<std::uint64_t>(bx) << (2 * kBlockBits)) |
           (static_cast<std::uint64_t>(by) << kBlockBits) | static_cast<std::uint64_t>(bz);
}

struct Grid {
    Eigen::Vector3d origin;
    double cell = 0.0;
    int block = 0;
    Eigen::Matrix<std::int64_t, 3, 1> blocks;  // per axis
    Eigen::Matrix<std::int64_t, 3, 1> cells;   // per axis = blocks * block

    double Coord(int axis, std::int64_t i) const {
        return origin[axis] + cell * static_cast<double>(i);
    }
    Eigen::Vector3d Corner(std::int64_t i, std::int64_t j, std::int64_t k) const {
        return {Coord(0, i), Coord(1, j), Coord(2, k)};
    }
    // Unique over all edges of the grid: 3 · linear corner id + axis, with corner dims cells + 1.
    std::uint64_t EdgeKey(std::int64_t i, std::int64_t j, std::int64_t k, int axis) const {
        const auto ny = static_cast<std::uint64_t>(cells[1] + 1);
        const auto nz = static_cast<std::uint64_t>(cells[2] + 1);
        const std::uint64_t linear =
            (static_cast<std::uint64_t>(i) * ny + static_cast<std::uint64_t>(j)) * nz +
            static_cast<std::uint64_t>(k);
        return linear * 3 + static_cast<std::uint64_t>(axis);
    }
};

struct Balls {
    std::vector<Eigen::Vector3f> centres;
    std::vector<float> radii;
};

Grid MakeGrid(const Balls& balls, const MarchingCubesParams& params) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (std::size_t b = 0; b < balls.centres.size(); ++b) {
        const Eigen::Vector3d c = balls.centres[b].cast<double>();
        const double r = balls.radii[b];
        if (!c.allFinite() || !std::isfinite(r) || r < 0.0) {
            throw InputError(detail::Str(kWhere, ": support ball ", b,
                                         " must have a finite centre and radius >= 0, got centre (",
                                         c.transpose(), ") radius ", r));
        }
        lo = lo.cwiseMin((c.array() - r).matrix());
        hi = hi.cwiseMax((c.array() + r).matrix());
    }
    Grid grid;
    const double side = (hi - lo).maxCoeff();
    grid.cell = params.cell_size > 0.0 ? params.cell_size : side / params.grid_resolution;
    if (!(grid.cell > 0.0)) {
        throw InputError(
            detail::Str(kWhere, ": the support balls enclose no volume, got side ", side));
    }
    grid.block = params.block_size;
    // One cell of padding below keeps corner 0 outside every ball.
    grid.origin = lo.array() - grid.cell;
    for (int a = 0; a < 3; ++a) {
        const double needed = std::ceil((hi[a] - grid.origin[a]) / grid.cell) + 1.0;
        const double blocks = std::ceil(needed / grid.block);
        if (!(blocks < static_cast<double>(kMaxBlocksPerAxis))) {
            throw ConfigError(detail::Str(kWhere, ": grid too fine, ", blocks,
                                          " blocks along axis ", a, " (max ", kMaxBlocksPerAxis - 1,
                                          "), got cell_size ", grid.cell));
        }
        grid.blocks[a] = static_cast<std::int64_t>(blocks);
        grid.cells[a] = grid.blocks[a] * grid.block;
    }
    const unsigned __int128 edges = static_cast<unsigned __int128>(grid.cells[0] + 1) *
                                    static_cast<unsigned __int128>(grid.cells[1] + 1) *
                                    static_cast<unsigned __int128>(grid.cells[2] + 1) * 3u;
    if (edges > std::numeric_limits<std::uint64_t>::max()) {
        throw ConfigError(detail::Str(kWhere, ": grid edge ids exceed 64 bits, got cells ",
                                      grid.cells.transpose(), " at cell_size ", grid.cell));
    }
    return grid;
}

// Corner index range [lo, hi] (per axis) of the grid corners inside ball b; lo > hi when empty.
void BallCornerRange(const Grid& grid, const Balls& balls, std::size_t b, std::int64_t lo[3],
                     std::int64_t hi[3]) {
    for (int a = 0; a < 3; ++a) {
        const double c = balls.centres[b][a];
        const double r = balls.radii[b];
        lo[a] = static_cast<std::int64_t>(std::ceil((c - r - grid.origin[a]) / grid.cell));
        hi[a] = static_cast<std::int64_t>(std::floor((c + r - grid.origin[a]) / grid.cell));
    }
}

// Blocks with their overlapping balls: block b (key) owns balls[ball_index[begin[b] ..
// begin[b+1])].
struct ActiveBlocks {
    std::vector<std::uint64_t> keys;
    std::vector<std::size_t> begin;
    std::vector<std::uint32_t> ball_index;
};

ActiveBlocks SplatBalls(const Grid& grid, const Balls& balls) {
    using Pair = std::pair<std::uint64_t, std::uint32_t>;
    tbb::enumerable_thread_specific<std::vector<Pair>> local_pairs;
    const std::int64_t B = grid.block;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, balls.centres.size()),
        [&](const tbb::blocked_range<std::size_t>& range) {
            auto& out = local_pairs.local();
            for (std::size_t b = range.begin(); b != range.end(); ++b) {
                std::int64_t lo[3], hi[3], bmin[3], bmax[3];
                BallCornerRange(grid, balls, b, lo, hi);
                bool empty = false;
                for (int a = 0; a < 3; ++a) {
                    // Block k evaluates corners [kB - 1, kB + B + 1] (one-corner
                    // halo for the extrapolation).
                    bmin[a] = std::max<std::int64_t>(0, FloorDiv(lo[a] - 2, B));
                    bmax[a] = std::min<std::int64_t>(grid.blocks[a] - 1, FloorDiv(hi[a] + 1, B));
                    empty = empty || lo[a] > hi[a] || bmin[a] > bmax[a];
                }
                if (empty) continue;
                for (std::int64_t x = bmin[0]; x <= bmax[0]; ++x)
                    for (std::int64_t y = bmin[1]; y <= bmax[1]; ++y)
                        for (std::int64_t z = bmin[2]; z <= bmax[2]; ++z)
                            out.emplace_back(BlockKey(x, y, z), static_cast<std::uint32_t>(b));
            }
        });
    std::vector<Pair> pairs;
    for (auto& v : local_pairs) pairs.insert(pairs.end(), v.begin(), v.end());
    tbb::parallel_sort(pairs.begin(), pairs.end());

    ActiveBlocks active;
    active.ball_index.resize(pairs.size());
    for (std::size_t p = 0; p < pairs.size(); ++p) {
        if (p == 0 || pairs[p].first != pairs[p - 1].first) {
            active.keys.push_back(pairs[p].first);
            active.begin.push_back(p);
        }
        active.ball_index[p] = pairs[p].second;
    }
    active.begin.push_back(pairs.size());
    return active;
}

struct BlockOutput {
    std::vector<std::uint64_t> keys;
    std::vector<Eigen::Vector3d> positions;
    std::vector<Eigen::Vector3i> triangles;  // local vertex indices
    std::size_t evaluated = 0;
    std::size_t defined = 0;
    std::size_t extrapolated = 0;
    std::size_t non_finite = 0;
};

// Per-thread working arrays of one block: corners with a one-corner halo, local coordinate
// u = global - block_start + 1 in [0, B + 2].
class BlockPolygoniser {
   public:
    BlockPolygoniser(const Grid& grid, const ImplicitField& field, int min_valid)
        : grid_(grid),
          field_(field),
          min_valid_(min_valid),
          n_(grid.block + 3),
          state_(static_cast<std::size_t>(n_) * n_ * n_),
          value_(state_.size()),
          gradient_(state_.size()),
          defined_rows_(static_cast<std::size_t>(n_) * n_),
          edge_vertex_(
              static_cast<std::size_t>(grid.block + 1) * (grid.block + 1) * (grid.block + 1) * 3,
              -1) {}

    void Run(std::uint64_t key, const Balls& balls, const std::uint32_t* ball_begin,
             const std::uint32_t* ball_end, BlockOutput& out) {
        const std::int64_t mask = kMaxBlocksPerAxis - 1;
        start_[0] = static_cast<std::int64_t>(key >> (2 * kBlockBits)) * grid_.block;
        start_[1] = static_cast<std::int64_t>((key >> kBlockBits) & mask) * grid_.block;
        start_[2] = static_cast<std::int64_t>(key & mask) * grid_.block;
        out_ = &out;
        std::fill(state_.begin(), state_.end(), kOutside);
        for (const std::uint32_t* b = ball_begin; b != ball_end; ++b) Mark(balls, *b);
        const int B = grid_.block;
        for (int u = 1; u <= B + 1; ++u)
            for (int v = 1; v <= B + 1; ++v) {
                std::pair<int, int>& defined = defined_rows_[static_cast<std::size_t>(u) * n_ + v];
                defined = {B + 2, 0};
                for (int w = 1; w <= B + 1; ++w) {
                    Evaluate(Index(u, v, w));
                    if (state_[Index(u, v, w)] != kDefined) continue;
                    defined.first = std::min(defined.first, w);
                    defined.second = w;
                }
            }
        MarkNeededCorners();
        for (int u = 1; u <= B + 1; ++u)
            for (int v = 1; v <= B + 1; ++v)
                for (int w = 1; w <= B + 1; ++w)
                    if (state_[Index(u, v, w)] == kNeeded) Extrapolate(u, v, w);
        for (int u = 1; u <= B; ++u)
            for (int v = 1; v <= B; ++v) {
                const std::pair<int, int> cells = CellsWithDefinedCorners(u, v);
                for (int w = cells.first; w <= cells.second; ++w) Polygonise(u, v, w);
            }
        for (std::size_t e : touched_edges_) edge_vertex_[e] = -1;
        touched_edges_.clear();
    }

   private:
    std::size_t Index(int u, int v, int w) const {
        return (static_cast<std::size_t>(u) * n_ + v) * n_ + w;
    }
    std::int64_t Global(int axis, int u) const { return start_[axis] + u - 1; }

    // Cells w of column (u, v) with a defined corner: only they can reach min_valid_corners >= 1.
    // A wall crosses a block as a thin slab, so most cells of an active block have none, and
    // testing all their corners twice cost as much as a third of the field evaluations.
    std::pair<int, int> CellsWithDefinedCorners(int u, int v) const {
        int lo = grid_.block + 2, hi = 0;
        for (int du = 0; du <= 1; ++du)
            for (int dv = 0; dv <= 1; ++dv) {
                const auto& rows = defined_rows_[static_cast<std::size_t>(u + du) * n_ + v + dv];
                lo = std::min(lo, rows.first);
                hi = std::max(hi, rows.second);
            }
        return {std::max(1, lo - 1), std::min(grid_.block, hi)};
    }

    void Mark(const Balls& balls, std::uint32_t b) {
        std::int64_t lo[3], hi[3];
        BallCornerRange(grid_, balls, b, lo, hi);
        int ulo[3], uhi[3];
        for (int a = 0; a < 3; ++a) {
            ulo[a] = static_cast<int>(std::max<std::int64_t>(lo[a] - start_[a] + 1, 0));
            uhi[a] = static_cast<int>(std::min<std::int64_t>(hi[a] - start_[a] + 1, n_ - 1));
            if (ulo[a] > uhi[a]) return;
        }
        const Eigen::Vector3d c = balls.centres[b].cast<double>();
        // Slightly inflated so that a corner on the sphere counts as inside in every block alike.
        const double r = static_cast<double>(balls.radii[b]) * (1.0 + 1e-9);
        const double r2 = r * r;
        for (int u = ulo[0]; u <= uhi[0]; ++u) {
            const double dx = grid_.Coord(0, Global(0, u)) - c[0];
            const double rx = r2 - dx * dx;
            if (rx < 0.0) continue;
            for (int v = ulo[1]; v <= uhi[1]; ++v) {
                const double dy = grid_.Coord(1, Global(1, v)) - c[1];
                const double ry = rx - dy * dy;
                if (ry < 0.0) continue;
                for (int w = ulo[2]; w <= uhi[2]; ++w) {
                    const double dz = grid_.Coord(2, Global(2, w)) - c[2];
                    if (dz * dz <= ry) {
                        std::uint8_t& s = state_[Index(u, v, w)];
                        if (s == kOutside) s = kMarked;
                    }
                }
            }
        }
    }

    void Evaluate(std::size_t index) {
        if (state_[index] != kMarked) return;
        const int w = static_cast<int>(index % n_);
        const int v = static_cast<int>((index / n_) % n_);
        const int u = static_cast<int>(index / (static_cast<std::size_t>(n_) * n_));
        const Eigen::Vector3d x = grid_.Corner(Global(0, u), Global(1, v), Global(2, w));
        double f = 0.0;
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        ++out_->evaluated;
        if (!field_.Evaluate(x, f, &g)) {
            state_[index] = kUndefined;
            return;
        }
        if (!std::isfinite(f) || !g.allFinite()) {
            ++out_->non_finite;
            state_[index] = kUndefined;
            return;
        }
        state_[index] = kDefined;
        value_[index] = f;
        gradient_[index] = g;
        ++out_->defined;
    }

    void CellCorners(int u, int v, int w, std::size_t idx[8]) const {
        for (int c = 0; c < 8; ++c)
            idx[c] = Index(u + detail::kCornerOffset[c][0], v + detail::kCornerOffset[c][1],
                           w + detail::kCornerOffset[c][2]);
    }

    int CountDefined(const std::size_t idx[8]) const {
        int n = 0;
        for (int c = 0; c < 8; ++c) n += state_[idx[c]] == kDefined;
        return n;
    }

    void MarkNeededCorners() {
        if (min_valid_ == 8) return;
        const int B = grid_.block;
        std::size_t idx[8];
        for (int u = 1; u <= B; ++u)
            for (int v = 1; v <= B; ++v) {
                const std::pair<int, int> cells = CellsWithDefinedCorners(u, v);
                for (int w = cells.first; w <= cells.second; ++w) {
                    CellCorners(u, v, w, idx);
                    const int n = CountDefined(idx);
                    if (n < min_valid_ || n == 8) continue;
                    for (int c = 0; c < 8; ++c)
                        if (state_[idx[c]] != kDefined) state_[idx[c]] = kNeeded;
                }
            }
    }

    // First-order extrapolation from every defined corner of the 3×3×3 neighbourhood, in a fixed
    // order, so that every block computes the same value for the same global corner.
    void Extrapolate(int u, int v, int w) {
        double sum = 0.0;
        int count = 0;
        for (int du = -1; du <= 1; ++du)
            for (int dv = -1; dv <= 1; ++dv)
                for (int dw = -1; dw <= 1; ++dw) {
                    if (du == 0 && dv == 0 && dw == 0) continue;
                    const std::size_t d = Index(u + du, v + dv, w + dw);
                    Evaluate(d);  // halo corners are evaluated only when needed
                    if (state_[d] != kDefined) continue;
                    const Eigen::Vector3d& g = gradient_[d];
                    sum += value_[d] - grid_.cell * (g[0] * du + g[1] * dv + g[2] * dw);
                    ++count;
                }
        const std::size_t index = Index(u, v, w);
        if (count == 0) {
            state_[index] = kUndefined;
            return;
        }
        value_[index] = sum / count;
        state_[index] = kExtrapolated;
        ++out_->extrapolated;
    }

    int EdgeVertex(int u, int v, int w, int axis, double f_lo, double f_hi) {
        const int B1 = grid_.block + 1;
        const std::size_t e =
            ((static_cast<std::size_t>(u - 1) * B1 + (v - 1)) * B1 + (w - 1)) * 3 + axis;
        if (edge_vertex_[e] >= 0) return edge_vertex_[e];
        const std::int64_t gi = Global(0, u), gj = Global(1, v), gk = Global(2, w);
        Eigen::Vector3d p = grid_.Corner(gi, gj, gk);
        const double t = f_lo / (f_lo - f_hi);
        const std::int64_t g[3] = {gi, gj, gk};
        p[axis] = grid_.origin[axis] + grid_.cell * (static_cast<double>(g[axis]) + t);
        const int id = static_cast<int>(out_->positions.size());
        out_->positions.push_back(p);
        out_->keys.push_back(grid_.EdgeKey(gi, gj, gk, axis));
        edge_vertex_[e] = id;
        touched_edges_.push_back(e);
        return id;
    }

    void Polygonise(int u, int v, int w) {
        std::size_t idx[8];
        CellCorners(u, v, w, idx);
        if (CountDefined(idx) < min_valid_) return;
        int cube = 0;
        for (int c = 0; c < 8; ++c) {
            const std::uint8_t s = state_[idx[c]];
            if (s != kDefined && s != kExtrapolated) return;
            if (value_[idx[c]] < 0.0) cube |= 1 << c;
        }
        const std::uint16_t edges = detail::kEdgeTable[cube];
        if (edges == 0) return;
        int vertex[12];
        for (int e = 0; e < 12; ++e) {
            if (!(edges & (1u << e))) continue;
            int a = detail::kEdgeCorners[e][0];
            int b = detail::kEdgeCorners[e][1];
            int axis = 0;
            while (detail::kCornerOffset[a][axis] == detail::kCornerOffset[b][axis]) ++axis;
            if (detail::kCornerOffset[a][axis] > detail::kCornerOffset[b][axis]) std::swap(a, b);
            vertex[e] =
                EdgeVertex(u + detail::kCornerOffset[a][0], v + detail::kCornerOffset[a][1],
                           w + detail::kCornerOffset[a][2], axis, value_[idx[a]], value_[idx[b]]);
        }
        for (int t = 0; detail::kTriTable[cube][t] != -1; t += 3) {
            const int a = vertex[detail::kTriTable[cube][t]];
            const int b = vertex[detail::kTriTable[cube][t + 1]];
            const int c = vertex[detail::kTriTable[cube][t + 2]];
            out_->triangles.emplace_back(a, kFlipWinding ? c : b, kFlipWinding ? b : c);
        }
    }

    const Grid& grid_;
    const ImplicitField& field_;
    const int min_valid_;
    const int n_;
    std::int64_t start_[3] = {0, 0, 0};
    std::vector<std::uint8_t> state_;
    std::vector<double> value_;
    std::vector<Eigen::Vector3d> gradient_;
    // Per column (u, v): first and last w in [1, B + 1] of a defined corner (first > last: none).
    std::vector<std::pair<int, int>> defined_rows_;
    std::vector<int> edge_vertex_;
    std::vector<std::size_t> touched_edges_;
    BlockOutput* out_ = nullptr;
};

}  // namespace

void MarchingCubesParams::Validate() const {
    if (cell_size == 0.0 && grid_resolution < 1) {
        throw ConfigError(
            detail::Str(kWhere, ": grid_resolution must be >= 1, got ", grid_resolution));
    }
    if (!(cell_size >= 0.0) || !std::isfinite(cell_size)) {
        throw ConfigError(detail::Str(kWhere, ": cell_size must be >= 0, got ", cell_size));
    }
    if (block_size < 4 || block_size > 128) {
        throw ConfigError(
            detail::Str(kWhere, ": block_size must be in [4, 128], got ", block_size));
    }
    if (min_valid_corners < 1 || min_valid_corners > 8) {
        throw ConfigError(
            detail::Str(kWhere, ": min_valid_corners must be in [1, 8], got ", min_valid_corners));
    }
    if (!(max_projection_shift_cells > 0.0)) {
        throw ConfigError(detail::Str(kWhere, ": max_projection_shift_cells must be > 0, got ",
                                      max_projection_shift_cells));
    }
    if (!(band_fraction > 0.0 && band_fraction <= 1.0)) {
        throw ConfigError(
            detail::Str(kWhere, ": band_fraction must be in (0, 1], got ", band_fraction));
    }
}

MarchingCubesResult ExtractIsoSurface(const ImplicitField& field, const MarchingCubesParams& params,
                                      const MarchingCubesProgress& progress) {
    params.Validate();
    const auto t_start = std::chrono::steady_clock::now();
    Balls balls;
    field.SupportBalls(balls.centres, balls.radii);
    if (balls.centres.empty() || balls.centres.size() != balls.radii.size()) {
        throw InputError(
            detail::Str(kWhere, ": the field needs support balls with one radius each, got ",
                        balls.centres.size(), " centres and ", balls.radii.size(), " radii"));
    }
    if (balls.centres.size() > std::numeric_limits<std::uint32_t>::max()) {
        throw InputError(
            detail::Str(kWhere, ": too many support balls, got ", balls.centres.size()));
    }
    const Grid grid = MakeGrid(balls, params);
    if (params.band_fraction < 1.0) {
        const float diagonal = static_cast<float>(std::sqrt(3.0) * grid.cell);
        for (float& r : balls.radii)
            r = std::min(r, std::max(static_cast<float>(params.band_fraction) * r, diagonal));
    }
    const ActiveBlocks active = SplatBalls(grid, balls);

    MarchingCubesResult result;
    MarchingCubesReport& report = result.report;
    report.cell_size = grid.cell;
    report.origin = grid.origin;
    report.cells = grid.cells;
    report.active_blocks = active.keys.size();
    report.total_blocks =
        static_cast<std::size_t>(grid.blocks[0] * grid.blocks[1] * grid.blocks[2]);

    // Extraction: every block independently, output kept per block so the result does not depend
    // on the schedule.
    std::vector<BlockOutput> outputs(active.keys.size());
    tbb::enumerable_thread_specific<BlockPolygoniser> workers(
        [&] { return BlockPolygoniser(grid, field, params.min_valid_corners); });
    std::mutex progress_mutex;
    std::size_t blocks_done = 0;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, active.keys.size(), 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          auto& worker = workers.local();
                          for (std::size_t b = range.begin(); b != range.end(); ++b) {
                              worker.Run(
                                  active.keys[b], balls, active.ball_index.data() + active.begin[b],
                                  active.ball_index.data() + active.begin[b + 1], outputs[b]);
                              if (progress) {
                                  std::lock_guard<std::mutex> lock(progress_mutex);
                                  ++blocks_done;
                                  progress(static_cast<double>(blocks_done) /
                                           static_cast<double>(active.keys.size()));
                              }
                          }
                      });
    std::vector<std::size_t> vertex_offset(outputs.size() + 1, 0);
    std::vector<std::size_t> triangle_offset(outputs.size() + 1, 0);
    for (std::size_t b = 0; b < outputs.size(); ++b) {
        vertex_offset[b + 1] = vertex_offset[b] + outputs[b].keys.size();
        triangle_offset[b + 1] = triangle_offset[b] + outputs[b].triangles.size();
        report.evaluated_corners += outputs[b].evaluated;
        report.defined_corners += outputs[b].defined;
        report.extrapolated_corners += outputs[b].extrapolated;
        report.non_finite_values += outputs[b].non_finite;
    }
    report.extract_seconds = detail::SecondsSince(t_start);

    // Welding: a grid edge always yields the same bits, so equal keys are equal vertices.
    const auto t_weld = std::chrono::steady_clock::now();
    const std::size_t raw_vertices = vertex_offset.back();
    if (raw_vertices > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
        throw InputError(
            detail::Str(kWhere, ": too many vertices for a 32-bit index mesh, got ", raw_vertices));
    }
    std::vector<std::pair<std::uint64_t, std::uint32_t>> order(raw_vertices);
    tbb::parallel_for(std::size_t{0}, outputs.size(), [&](std::size_t b) {
        for (std::size_t v = 0; v < outputs[b].keys.size(); ++v)
            order[vertex_offset[b] + v] = {outputs[b].keys[v],
                                           static_cast<std::uint32_t>(vertex_offset[b] + v)};
    });
    tbb::parallel_sort(order.begin(), order.end());
    std::vector<int> welded_id(raw_vertices);
    std::vector<Eigen::Vector3d> positions;
    std::vector<std::size_t> first_of;
    for (std::size_t i = 0; i < raw_vertices; ++i) {
        if (i == 0 || order[i].first != order[i - 1].first) first_of.push_back(order[i].second);
        welded_id[order[i].second] = static_cast<int>(first_of.size() - 1);
    }
    positions.resize(first_of.size());
    tbb::parallel_for(std::size_t{0}, first_of.size(), [&](std::size_t i) {
        const std::size_t raw = first_of[i];
        const std::size_t b = static_cast<std::size_t>(
            std::upper_bound(vertex_offset.begin(), vertex_offset.end(), raw) -
            vertex_offset.begin() - 1);
        positions[i] = outputs[b].positions[raw - vertex_offset[b]];
    });
    result.mesh.triangles.resize(triangle_offset.back());
    tbb::parallel_for(std::size_t{0}, outputs.size(), [&](std::size_t b) {
        const std::size_t base = vertex_offset[b];
        for (std::size_t t = 0; t < outputs[b].triangles.size(); ++t) {
            const Eigen::Vector3i& tri = outputs[b].triangles[t];
            result.mesh.triangles[triangle_offset[b] + t] = {
                welded_id[base + tri[0]], welded_id[base + tri[1]], welded_id[base + tri[2]]};
        }
    });
    outputs.clear();
    outputs.shrink_to_fit();
    report.weld_seconds = detail::SecondsSince(t_weld);

    // Projection onto the zero set; a failed or runaway projection keeps the grid position.
    const auto t_project = std::chrono::steady_clock::now();
    result.mesh.vertices.resize(positions.size());
    std::atomic<std::size_t> failures{0};
    const double max_shift = params.max_projection_shift_cells * grid.cell;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, positions.size()),
        [&](const tbb::blocked_range<std::size_t>& range) {
            std::size_t local_failures = 0;
            for (std::size_t i = range.begin(); i != range.end(); ++i) {
                Eigen::Vector3d p = positions[i];
                if (params.project_vertices) {
                    Eigen::Vector3d x = p, normal;
                    if (field.Project(x, &normal) && x.allFinite() && (x - p).norm() <= max_shift) {
                        p = x;
                    } else {
                        ++local_failures;
                    }
                }
                result.mesh.vertices[i] = p.cast<float>();
            }
            failures += local_failures;
        });
    report.projection_failures = failures;
    report.project_seconds = detail::SecondsSince(t_project);
    report.vertices = result.mesh.vertices.size();
    report.triangles = result.mesh.triangles.size();
    report.seconds = detail::SecondsSince(t_start);
    return result;
}

}  // namespace pipewall
