#include "pipewall/recon/marching_cubes.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <functional>

#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <random>
#include <unordered_map>
#include <utility>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

// An exact signed distance with its closest-point map; the fields below restrict it to a domain.
class Sdf {
   public:
    virtual ~Sdf() = default;
    virtual double Value(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const = 0;
    virtual Eigen::Vector3d Closest(const Eigen::Vector3d& x) const = 0;
};

class SphereSdf : public Sdf {
   public:
    SphereSdf(Eigen::Vector3d centre, double radius) : c_(std::move(centre)), r_(radius) {}
    double Value(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const override {
        const Eigen::Vector3d d = x - c_;
        if (gradient) *gradient = d.normalized();
        return d.norm() - r_;
    }
    Eigen::Vector3d Closest(const Eigen::Vector3d& x) const override {
        return c_ + r_ * (x - c_).normalized();
    }

   private:
    Eigen::Vector3d c_;
    double r_;
};

// Along the x axis, positive outside the cylinder of radius r.
class CylinderSdf : public Sdf {
   public:
    explicit CylinderSdf(double radius) : r_(radius) {}
    double Value(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const override {
        const Eigen::Vector3d radial(0.0, x.y(), x.z());
        if (gradient) *gradient = radial.normalized();
        return radial.norm() - r_;
    }
    Eigen::Vector3d Closest(const Eigen::Vector3d& x) const override {
        const Eigen::Vector3d radial(0.0, x.y(), x.z());
        return Eigen::Vector3d(x.x(), 0.0, 0.0) + r_ * radial.normalized();
    }

   private:
    double r_;
};

// A pipe wall between r_in and r_out along x, positive outside the material: the outer wall faces
// away from the axis and the inner wall towards it.
class ShellSdf : public Sdf {
   public:
    ShellSdf(double r_in, double r_out) : mid_(0.5 * (r_in + r_out)), half_(0.5 * (r_out - r_in)) {}
    double Value(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const override {
        const Eigen::Vector3d radial(0.0, x.y(), x.z());
        const double r = radial.norm();
        const double s = r >= mid_ ? 1.0 : -1.0;
        if (gradient) *gradient = s * radial / r;
        return std::abs(r - mid_) - half_;
    }
    Eigen::Vector3d Closest(const Eigen::Vector3d& x) const override {
        const Eigen::Vector3d radial(0.0, x.y(), x.z());
        const double r = radial.norm();
        const double target = r >= mid_ ? mid_ + half_ : mid_ - half_;
        return Eigen::Vector3d(x.x(), 0.0, 0.0) + target * radial / r;
    }

   private:
    double mid_, half_;
};

// Tilted plane through `point` with unit normal `normal`.
class PlaneSdf : public Sdf {
   public:
    PlaneSdf(Eigen::Vector3d point, Eigen::Vector3d normal)
        : p_(std::move(point)), n_(normal.normalized()) {}
    double Value(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const override {
        if (gradient) *gradient = n_;
        return (x - p_).dot(n_);
    }
    Eigen::Vector3d Closest(const Eigen::Vector3d& x) const override {
        return x - (x - p_).dot(n_) * n_;
    }

   private:
    Eigen::Vector3d p_, n_;
};

// The SDF, defined only inside balls (centre, radius): with a single big ball it is defined
// everywhere near the surface; with balls of radius ρ around surface samples it behaves like a
// RIMLS field, undefined farther than ρ from the data.
class BallField : public ImplicitField {
   public:
    BallField(std::shared_ptr<const Sdf> sdf, std::vector<Eigen::Vector3f> centres, float radius)
        : sdf_(std::move(sdf)), centres_(std::move(centres)), radius_(radius) {
        for (std::size_t i = 0; i < centres_.size(); ++i) grid_[CellOf(centres_[i])].push_back(i);
    }
    bool Evaluate(const Eigen::Vector3d& x, double& value,
                  Eigen::Vector3d* gradient) const override {
        if (!InDomain(x)) return false;
        value = sdf_->Value(x, gradient);
        return true;
    }
    bool Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const override {
        if (!InDomain(x)) return false;
        const Eigen::Vector3d p = sdf_->Closest(x);
        if (normal) sdf_->Value(p, normal);
        x = p;
        return true;
    }
    void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                      std::vector<float>& radii) const override {
        centres = centres_;
        radii.assign(centres_.size(), radius_);
    }

   private:
    using Key = std::int64_t;
    Key CellOf(const Eigen::Vector3f& p) const {
        return Key3(static_cast<std::int64_t>(std::floor(p.x() / radius_)),
                    static_cast<std::int64_t>(std::floor(p.y() / radius_)),
                    static_cast<std::int64_t>(std::floor(p.z() / radius_)));
    }
    static Key Key3(std::int64_t i, std::int64_t j, std::int64_t k) {
        return ((i + (1 << 20)) << 42) | ((j + (1 << 20)) << 21) | (k + (1 << 20));
    }
    bool InDomain(const Eigen::Vector3d& x) const {
        const auto ci = static_cast<std::int64_t>(std::floor(x.x() / radius_));
        const auto cj = static_cast<std::int64_t>(std::floor(x.y() / radius_));
        const auto ck = static_cast<std::int64_t>(std::floor(x.z() / radius_));
        for (std::int64_t i = ci - 1; i <= ci + 1; ++i)
            for (std::int64_t j = cj - 1; j <= cj + 1; ++j)
                for (std::int64_t k = ck - 1; k <= ck + 1; ++k) {
                    const auto it = grid_.find(Key3(i, j, k));
                    if (it == grid_.end()) continue;
                    for (std::size_t s : it->second)
                        if ((x - centres_[s].cast<double>()).squaredNorm() <
                            double(radius_) * radius_)
                            return true;
                }
        return false;
    }

    std::shared_ptr<const Sdf> sdf_;
    std::vector<Eigen::Vector3f> centres_;
    float radius_;
    std::unordered_map<Key, std::vector<std::size_t>> grid_;
};

// Not a distance: the gyroid's many saddles exercise every ambiguous cube case; clipped by a ball
// so that the surface is closed.
class ClippedGyroid : public ImplicitField {
   public:
    bool Evaluate(const Eigen::Vector3d& x, double& value,
                  Eigen::Vector3d* gradient) const override {
        const double k = 0.7;
        const double g = std::sin(k * x.x()) * std::cos(k * x.y()) +
                         std::sin(k * x.y()) * std::cos(k * x.z()) +
                         std::sin(k * x.z()) * std::cos(k * x.x());
        value = std::max(g, x.norm() - 9.0);
        if (gradient) *gradient = Eigen::Vector3d::UnitX();  // unused: fully defined field
        return true;
    }
    bool Project(Eigen::Vector3d&, Eigen::Vector3d*) const override { return false; }
    void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                      std::vector<float>& radii) const override {
        centres = {Eigen::Vector3f(0.3f, -0.2f, 0.1f)};
        radii = {10.5f};
    }
};

struct EdgeUse {
    int forward = 0;   // a -> b with a < b
    int backward = 0;  // b -> a
};

std::map<std::pair<int, int>, EdgeUse> EdgeUses(const TriangleMesh& mesh) {
    std::map<std::pair<int, int>, EdgeUse> uses;
    for (const auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) {
            const int a = t[e], b = t[(e + 1) % 3];
            if (a < b)
                ++uses[{a, b}].forward;
            else
                ++uses[{b, a}].backward;
        }
    return uses;
}

// Every edge used once in each direction: closed, manifold and consistently oriented.
void ExpectClosedAndOriented(const TriangleMesh& mesh) {
    std::size_t bad = 0;
    for (const auto& [edge, use] : EdgeUses(mesh)) bad += use.forward != 1 || use.backward != 1;
    EXPECT_EQ(bad, 0u);
}

Eigen::Vector3d Centroid(const TriangleMesh& m, const Eigen::Vector3i& t) {
    return (m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]).cast<double>() / 3.0;
}

Eigen::Vector3d AreaNormal(const TriangleMesh& m, const Eigen::Vector3i& t) {
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>();
    return 0.5 * (m.vertices[t[1]].cast<double>() - a).cross(m.vertices[t[2]].cast<double>() - a);
}

void ExpectAllFinite(const TriangleMesh& mesh) {
    for (const auto& v : mesh.vertices) ASSERT_TRUE(v.allFinite());
    for (const auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) {
            ASSERT_GE(t[e], 0);
            ASSERT_LT(t[e], static_cast<int>(mesh.vertices.size()));
        }
}

// Faces point to positive f: the area normal agrees with the SDF gradient at the centroid.
void ExpectFacesTowardPositive(const TriangleMesh& mesh, const Sdf& sdf) {
    std::size_t wrong = 0;
    for (const auto& t : mesh.triangles) {
        Eigen::Vector3d g;
        sdf.Value(Centroid(mesh, t), &g);
        wrong += AreaNormal(mesh, t).dot(g) <= 0.0;
    }
    EXPECT_EQ(wrong, 0u);
}

double MaxSurfaceDistance(const TriangleMesh& mesh, const Sdf& sdf) {
    double worst = 0.0;
    for (const auto& v : mesh.vertices)
        worst = std::max(worst, std::abs(sdf.Value(v.cast<double>(), nullptr)));
    return worst;
}

std::shared_ptr<BallField> WholeSphere(const Eigen::Vector3d& c, double r) {
    return std::make_shared<BallField>(std::make_shared<SphereSdf>(c, r),
                                       std::vector<Eigen::Vector3f>{c.cast<float>()},
                                       static_cast<float>(1.3 * r));
}

TEST(ExtractIsoSurface, SphereIsClosedAccurateAndFacesOutward) {
    const Eigen::Vector3d c(1.234, -2.5, 0.77);
    const double r = 10.0;
    const auto field = WholeSphere(c, r);
    MarchingCubesParams params;
    params.grid_resolution = 48;
    params.block_size = 8;
    const auto result = ExtractIsoSurface(*field, params);
    const TriangleMesh& m = result.mesh;
    ASSERT_FALSE(m.empty());
    ExpectAllFinite(m);
    ExpectClosedAndOriented(m);
    // Euler characteristic of a sphere.
    const auto edges = EdgeUses(m).size();
    EXPECT_EQ(static_cast<long>(m.vertices.size()) - static_cast<long>(edges) +
                  static_cast<long>(m.triangles.size()),
              2);
    ExpectFacesTowardPositive(m, SphereSdf(c, r));
    EXPECT_LT(MaxSurfaceDistance(m, SphereSdf(c, r)), 1e-5);
    double area = 0.0;
    for (const auto& t : m.triangles) area += AreaNormal(m, t).norm();
    EXPECT_NEAR(area, 4.0 * M_PI * r * r, 0.01 * 4.0 * M_PI * r * r);
    EXPECT_EQ(result.report.vertices, m.vertices.size());
    EXPECT_EQ(result.report.triangles, m.triangles.size());
    EXPECT_EQ(result.report.projection_failures, 0u);
    EXPECT_GT(result.report.active_blocks, 0u);
    EXPECT_NEAR(result.report.cell_size, 2.0 * 1.3 * r / 48, 1e-5);
}

TEST(ExtractIsoSurface, UnprojectedVerticesLieWithinACellOfTheSurface) {
    const Eigen::Vector3d c(0.1, 0.2, 0.3);
    const auto field = WholeSphere(c, 5.0);
    MarchingCubesParams params;
    params.cell_size = 0.4;
    params.project_vertices = false;
    const auto result = ExtractIsoSurface(*field, params);
    ExpectClosedAndOriented(result.mesh);
    // Linear interpolation of an exact distance along a grid edge: error far below a cell.
    EXPECT_LT(MaxSurfaceDistance(result.mesh, SphereSdf(c, 5.0)), 0.05);
}

TEST(ExtractIsoSurface, AmbiguousCasesStayClosedAcrossBlocks) {
    ClippedGyroid field;
    MarchingCubesParams params;
    params.cell_size = 0.37;
    params.block_size = 8;
    params.project_vertices = false;
    const auto result = ExtractIsoSurface(field, params);
    ASSERT_GT(result.mesh.triangles.size(), 1000u);
    ExpectAllFinite(result.mesh);
    ExpectClosedAndOriented(result.mesh);
}

TEST(ExtractIsoSurface, BlockSizeAndThreadCountDoNotChangeTheMesh) {
    // A sampled sphere so that the extrapolation across block faces is exercised too.
    const Eigen::Vector3d c(0.3, 0.1, -0.2);
    const double r = 8.0;
    std::vector<Eigen::Vector3f> samples;
    const int n = 1500;
    for (int i = 0; i < n; ++i) {  // Fibonacci sphere, spacing ≈ 0.73 mm
        const double z = 1.0 - 2.0 * (i + 0.5) / n;
        const double phi = i * M_PI * (3.0 - std::sqrt(5.0));
        const double s = std::sqrt(1.0 - z * z);
        samples.push_back((c + r * Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), z))
                              .cast<float>());
    }
    BallField field(std::make_shared<SphereSdf>(c, r), samples, 1.6f);
    MarchingCubesParams params;
    params.cell_size = 1.7;
    params.block_size = 4;
    TriangleMesh reference;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        reference = ExtractIsoSurface(field, params).mesh;
    }
    ASSERT_FALSE(reference.empty());
    ExpectClosedAndOriented(reference);
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        const auto again = ExtractIsoSurface(field, params).mesh;
        EXPECT_EQ(again.vertices, reference.vertices);
        EXPECT_EQ(again.triangles, reference.triangles);
    }
    // Other block sizes: same vertices in the same order; triangles come block by block, so
    // compare them as a set (each rotated to start at its smallest index, winding kept).
    const auto canonical = [](std::vector<Eigen::Vector3i> tris) {
        for (auto& t : tris)
            while (t[0] > t[1] || t[0] > t[2]) t = Eigen::Vector3i(t[1], t[2], t[0]);
        std::sort(tris.begin(), tris.end(), [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
            return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
        });
        return tris;
    };
    const auto reference_set = canonical(reference.triangles);
    for (int block : {7, 32}) {
        params.block_size = block;
        const auto other = ExtractIsoSurface(field, params).mesh;
        EXPECT_EQ(other.vertices, reference.vertices) << "block " << block;
        EXPECT_EQ(canonical(other.triangles), reference_set) << "block " << block;
    }
}

TEST(ExtractIsoSurface, HighResolutionGridNeedsMoreThan32BitIds) {
    // Two small spheres 170 mm apart at resolution 1500: the far sphere's edge ids pass 2^32.
    const Eigen::Vector3d a(0.0, 0.0, 0.0), b(100.0, 100.0, 100.0);
    const double r = 0.5;
    class TwoSpheres : public ImplicitField {
       public:
        TwoSpheres(Eigen::Vector3d a, Eigen::Vector3d b, double r) : a_(a, r), b_(b, r), ca_(a),
            cb_(b), r_(r) {}
        bool Evaluate(const Eigen::Vector3d& x, double& value,
                      Eigen::Vector3d* gradient) const override {
            value = Near(x).Value(x, gradient);
            return true;
        }
        bool Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const override {
            x = Near(x).Closest(x);
            return true;
        }
        void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                          std::vector<float>& radii) const override {
            centres = {ca_.cast<float>(), cb_.cast<float>()};
            radii = {float(2 * r_), float(2 * r_)};
        }
        const SphereSdf& Near(const Eigen::Vector3d& x) const {
            return (x - ca_).squaredNorm() < (x - cb_).squaredNorm() ? a_ : b_;
        }

       private:
        SphereSdf a_, b_;
        Eigen::Vector3d ca_, cb_;
        double r_;
    };
    TwoSpheres field(a, b, r);
    MarchingCubesParams params;
    params.grid_resolution = 1500;
    const auto result = ExtractIsoSurface(field, params);
    const auto& cells = result.report.cells;
    const double corner_ids = double(cells[0] + 1) * double(cells[1] + 1) * double(cells[2] + 1);
    EXPECT_GT(corner_ids * 3.0, std::pow(2.0, 32));
    EXPECT_LE(result.report.active_blocks, 16u);
    ExpectAllFinite(result.mesh);
    ExpectClosedAndOriented(result.mesh);
    std::size_t near_b = 0;
    for (const auto& v : result.mesh.vertices) {
        const Eigen::Vector3d p = v.cast<double>();
        EXPECT_LT(std::abs(field.Near(p).Value(p, nullptr)), 1e-4);
        near_b += (p - b).norm() < 1.0;
    }
    EXPECT_GT(near_b, 100u);
    EXPECT_LT(near_b, result.mesh.vertices.size());
    // Two spheres: Euler characteristic 4.
    const auto edges = EdgeUses(result.mesh).size();
    EXPECT_EQ(static_cast<long>(result.mesh.vertices.size()) - static_cast<long>(edges) +
                  static_cast<long>(result.mesh.triangles.size()),
              4);
}

// Samples of a square patch [0, side]² of a tilted plane, spacing s.
struct PlanePatch {
    Eigen::Vector3d origin{0.31, -0.17, 0.05};
    Eigen::Vector3d u, v, n;
    double side = 30.0;
    double s = 1.0;
    std::vector<Eigen::Vector3f> samples;

    PlanePatch() {
        n = Eigen::Vector3d(0.21, -0.33, 1.0).normalized();
        u = n.cross(Eigen::Vector3d::UnitX()).normalized();
        v = n.cross(u);
        for (double a = 0.0; a <= side + 1e-9; a += s)
            for (double b = 0.0; b <= side + 1e-9; b += s)
                samples.push_back((origin + a * u + b * v).cast<float>());
    }
    Eigen::Vector2d Uv(const Eigen::Vector3d& p) const {
        return {(p - origin).dot(u), (p - origin).dot(v)};
    }
};

double AreaInside(const TriangleMesh& m, const std::function<bool(const Eigen::Vector3d&)>& in) {
    double area = 0.0;
    for (const auto& t : m.triangles)
        if (in(Centroid(m, t))) area += AreaNormal(m, t).norm();
    return area;
}

// The mesh covers the patch (area >= 99 %), is manifold, and has boundary edges only at the outer
// rim, beyond the data: no crack.
void ExpectPatchCoveredWithoutCracks(const TriangleMesh& m, const PlanePatch& patch,
                                     const std::string& label) {
    const double covered = AreaInside(m, [&](const Eigen::Vector3d& p) {
        const Eigen::Vector2d uv = patch.Uv(p);
        return uv.minCoeff() >= 0.0 && uv.maxCoeff() <= patch.side;
    });
    EXPECT_GE(covered / (patch.side * patch.side), 0.99) << label;
    std::size_t inner_boundary = 0;
    for (const auto& [edge, use] : EdgeUses(m)) {
        ASSERT_LE(use.forward, 1) << label;
        ASSERT_LE(use.backward, 1) << label;
        if (use.forward + use.backward == 2) continue;
        const Eigen::Vector3d mid =
            0.5 * (m.vertices[edge.first] + m.vertices[edge.second]).cast<double>();
        const Eigen::Vector2d uv = patch.Uv(mid);
        inner_boundary += uv.minCoeff() > patch.s && uv.maxCoeff() < patch.side - patch.s;
    }
    EXPECT_EQ(inner_boundary, 0u) << label;
}

TEST(ExtractIsoSurface, CoarseCellsDoNotCrackASampledPlane) {
    PlanePatch patch;
    const auto sdf = std::make_shared<PlaneSdf>(patch.origin, patch.n);
    // ρ = 2.2 s, as RIMLS with filter scale 2 gives.
    BallField field(sdf, patch.samples, static_cast<float>(2.2 * patch.s));
    const auto inside = [&](const Eigen::Vector3d& p) {
        const Eigen::Vector2d uv = patch.Uv(p);
        return uv.minCoeff() >= 0.0 && uv.maxCoeff() <= patch.side;
    };
    const double data_area = patch.side * patch.side;
    for (double cell : {0.5, 1.2, 1.8, 2.5}) {
        MarchingCubesParams params;
        params.cell_size = cell * patch.s;
        params.block_size = 8;
        const auto result = ExtractIsoSurface(field, params);
        const TriangleMesh& m = result.mesh;
        ExpectAllFinite(m);
        ExpectPatchCoveredWithoutCracks(m, patch, "cell " + std::to_string(cell));
        ExpectFacesTowardPositive(m, *sdf);
        EXPECT_LT(MaxSurfaceDistance(m, *sdf), 1e-4);
    }
    // MeshLab's rule (all 8 corners defined) shreds the same patch at 2.5 s: the case above is
    // not trivially easy.
    MarchingCubesParams meshlab;
    meshlab.cell_size = 2.5 * patch.s;
    meshlab.min_valid_corners = 8;
    const auto shredded = ExtractIsoSurface(field, meshlab);
    EXPECT_LT(AreaInside(shredded.mesh, inside) / data_area, 0.9);
}

TEST(ExtractIsoSurface, NarrowBandKeepsAFineGridClosedWithFewerEvaluations) {
    PlanePatch patch;
    const auto sdf = std::make_shared<PlaneSdf>(patch.origin, patch.n);
    BallField field(sdf, patch.samples, static_cast<float>(2.2 * patch.s));
    MarchingCubesParams params;
    params.cell_size = 0.3 * patch.s;
    params.block_size = 16;
    const auto full = ExtractIsoSurface(field, params);
    params.band_fraction = 0.5;
    const auto narrow = ExtractIsoSurface(field, params);
    EXPECT_LT(double(narrow.report.evaluated_corners), 0.6 * double(full.report.evaluated_corners));
    ExpectPatchCoveredWithoutCracks(narrow.mesh, patch, "band 0.5");
    EXPECT_LT(MaxSurfaceDistance(narrow.mesh, *sdf), 1e-4);
}

TEST(ExtractIsoSurface, CoarseCellsDoNotCrackASampledCylinder) {
    const double radius = 25.0, length = 40.0, s = 1.0;
    std::vector<Eigen::Vector3f> samples;
    const int n_theta = static_cast<int>(std::round(2.0 * M_PI * radius / s));
    for (double x = 0.0; x <= length + 1e-9; x += s)
        for (int j = 0; j < n_theta; ++j) {
            const double t = 2.0 * M_PI * j / n_theta;
            samples.emplace_back(float(x), float(radius * std::cos(t)), float(radius * std::sin(t)));
        }
    const auto sdf = std::make_shared<CylinderSdf>(radius);
    BallField field(sdf, samples, static_cast<float>(2.2 * s));
    MarchingCubesParams params;
    params.cell_size = 2.5 * s;
    const auto result = ExtractIsoSurface(field, params);
    const TriangleMesh& m = result.mesh;
    ExpectAllFinite(m);
    const double area = AreaInside(m, [&](const Eigen::Vector3d& p) {
        return p.x() >= 0.0 && p.x() <= length;
    });
    EXPECT_GE(area / (2.0 * M_PI * radius * length), 0.99);
    EXPECT_LE(area / (2.0 * M_PI * radius * length), 1.01);
    ExpectFacesTowardPositive(m, *sdf);
    std::size_t inner_boundary = 0;
    for (const auto& [edge, use] : EdgeUses(m)) {
        if (use.forward == 1 && use.backward == 1) continue;
        const double x = 0.5 * (m.vertices[edge.first].x() + m.vertices[edge.second].x());
        inner_boundary += x > s && x < length - s;
    }
    EXPECT_EQ(inner_boundary, 0u);
}

TEST(ExtractIsoSurface, ShellWallsFaceAwayFromTheMaterial) {
    const double r_in = 20.0, r_out = 26.0, length = 30.0, s = 0.8;
    std::vector<Eigen::Vector3f> samples;
    for (double r : {r_in, r_out}) {
        const int n_theta = static_cast<int>(std::round(2.0 * M_PI * r / s));
        for (double x = 0.0; x <= length + 1e-9; x += s)
            for (int j = 0; j < n_theta; ++j) {
                const double t = 2.0 * M_PI * (j + 0.5 * (r == r_out)) / n_theta;
                samples.emplace_back(float(x), float(r * std::cos(t)), float(r * std::sin(t)));
            }
    }
    const auto sdf = std::make_shared<ShellSdf>(r_in, r_out);
    BallField field(sdf, samples, static_cast<float>(2.2 * s));
    MarchingCubesParams params;
    params.cell_size = 1.0;
    const auto result = ExtractIsoSurface(field, params);
    const TriangleMesh& m = result.mesh;
    ExpectAllFinite(m);
    ExpectFacesTowardPositive(m, *sdf);
    // Past the open ends the surface continues about a cell beyond the field's domain, where
    // projection is impossible; elsewhere vertices sit on the walls.
    std::size_t off_surface = 0;
    for (const auto& v : m.vertices) {
        const double d = std::abs(sdf->Value(v.cast<double>(), nullptr));
        EXPECT_LT(d, 0.1);
        off_surface += d > 1e-4 && v.x() > s && v.x() < length - s;
    }
    EXPECT_EQ(off_surface, 0u);
    EXPECT_GT(result.report.projection_failures, 0u);
    double inner = 0.0, outer = 0.0;
    for (const auto& t : m.triangles) {
        const Eigen::Vector3d c = Centroid(m, t);
        if (c.x() < 0.0 || c.x() > length) continue;
        (std::hypot(c.y(), c.z()) < 0.5 * (r_in + r_out) ? inner : outer) +=
            AreaNormal(m, t).norm();
    }
    EXPECT_NEAR(inner / (2.0 * M_PI * r_in * length), 1.0, 0.01);
    EXPECT_NEAR(outer / (2.0 * M_PI * r_out * length), 1.0, 0.01);
}

TEST(ExtractIsoSurface, FailedProjectionsKeepGridPositionsAndAreCounted) {
    const Eigen::Vector3d c(0.0, 0.0, 0.0);
    class NoProjection : public ImplicitField {
       public:
        explicit NoProjection(std::shared_ptr<BallField> f) : f_(std::move(f)) {}
        bool Evaluate(const Eigen::Vector3d& x, double& v, Eigen::Vector3d* g) const override {
            return f_->Evaluate(x, v, g);
        }
        bool Project(Eigen::Vector3d&, Eigen::Vector3d*) const override { return false; }
        void SupportBalls(std::vector<Eigen::Vector3f>& c, std::vector<float>& r) const override {
            f_->SupportBalls(c, r);
        }

       private:
        std::shared_ptr<BallField> f_;
    };
    NoProjection field(WholeSphere(c, 4.0));
    MarchingCubesParams params;
    params.cell_size = 0.5;
    const auto result = ExtractIsoSurface(field, params);
    EXPECT_EQ(result.report.projection_failures, result.mesh.vertices.size());
    EXPECT_GT(MaxSurfaceDistance(result.mesh, SphereSdf(c, 4.0)), 1e-4);
    EXPECT_LT(MaxSurfaceDistance(result.mesh, SphereSdf(c, 4.0)), 0.1);
}

TEST(ExtractIsoSurface, NonFiniteFieldValuesNeverReachTheMesh) {
    class NanCap : public ImplicitField {
       public:
        bool Evaluate(const Eigen::Vector3d& x, double& v, Eigen::Vector3d* g) const override {
            v = x.z() > 2.0 ? std::nan("") : x.norm() - 3.0;
            if (g) *g = x.normalized();
            return true;
        }
        bool Project(Eigen::Vector3d& x, Eigen::Vector3d*) const override {
            x = Eigen::Vector3d::Constant(std::nan(""));
            return true;
        }
        void SupportBalls(std::vector<Eigen::Vector3f>& c, std::vector<float>& r) const override {
            c = {Eigen::Vector3f::Zero()};
            r = {4.0f};
        }
    };
    NanCap field;
    MarchingCubesParams params;
    params.cell_size = 0.3;
    const auto result = ExtractIsoSurface(field, params);
    EXPECT_GT(result.report.non_finite_values, 0u);
    EXPECT_EQ(result.report.projection_failures, result.mesh.vertices.size());
    ASSERT_FALSE(result.mesh.empty());
    ExpectAllFinite(result.mesh);
}

TEST(ExtractIsoSurface, ReportsProgressUpToOne) {
    const auto field = WholeSphere(Eigen::Vector3d::Zero(), 3.0);
    MarchingCubesParams params;
    params.cell_size = 0.2;
    params.block_size = 8;
    std::vector<double> seen;
    ExtractIsoSurface(*field, params, [&](double f) { seen.push_back(f); });
    ASSERT_FALSE(seen.empty());
    EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
    EXPECT_DOUBLE_EQ(seen.back(), 1.0);
}

TEST(MarchingCubesParams, RejectsOutOfRangeValues) {
    const auto expect_error = [](MarchingCubesParams p, const char* key) {
        try {
            p.Validate();
            ADD_FAILURE() << "no error for " << key;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("recon.marching_cubes"), std::string::npos);
        }
    };
    MarchingCubesParams p;
    p.grid_resolution = 0;
    expect_error(p, "grid_resolution");
    p = {};
    p.cell_size = -1.0;
    expect_error(p, "cell_size");
    p = {};
    p.block_size = 2;
    expect_error(p, "block_size");
    p = {};
    p.min_valid_corners = 9;
    expect_error(p, "min_valid_corners");
    p = {};
    p.max_projection_shift_cells = 0.0;
    expect_error(p, "max_projection_shift_cells");
    p = {};
    p.band_fraction = 0.0;
    expect_error(p, "band_fraction");
    p.band_fraction = 1.5;
    expect_error(p, "band_fraction");
    EXPECT_NO_THROW(MarchingCubesParams{}.Validate());
}

TEST(ExtractIsoSurface, RejectsFieldWithoutSupport) {
    class Empty : public ImplicitField {
       public:
        bool Evaluate(const Eigen::Vector3d&, double&, Eigen::Vector3d*) const override {
            return false;
        }
        bool Project(Eigen::Vector3d&, Eigen::Vector3d*) const override { return false; }
        void SupportBalls(std::vector<Eigen::Vector3f>& c, std::vector<float>& r) const override {
            c.clear();
            r.clear();
        }
    };
    EXPECT_THROW(ExtractIsoSurface(Empty{}), InputError);
}

}  // namespace
}  // namespace pipewall
