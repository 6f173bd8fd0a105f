#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "pipewall/error.h"
#include "pipewall/synth/synth_pipe.h"
#include "synth/detail/synth_internal.h"

namespace pipewall {

TriangleMesh TessellateWall(const PipeModel& model, Wall wall, double dx, double dtheta_deg) {
    if (!(dx > 0.0)) throw ConfigError("synth: mesh_dx must be > 0, got " + detail::ToText(dx));
    if (!(dtheta_deg > 0.0)) {
        throw ConfigError("synth: mesh_dtheta_deg must be > 0, got " + detail::ToText(dtheta_deg));
    }
    // The small tolerance keeps a step that divides the range exactly from gaining a cell.
    const int n_x = std::max(1, static_cast<int>(std::ceil(model.length() / dx - 1e-9)));
    const int n_theta = std::max(3, static_cast<int>(std::ceil(360.0 / dtheta_deg - 1e-9)));
    const double step_x = model.length() / n_x;
    const double step_theta = 2.0 * M_PI / n_theta;

    TriangleMesh mesh;
    mesh.vertices.resize(static_cast<std::size_t>(n_x + 1) * n_theta);
    tbb::parallel_for(tbb::blocked_range<int>(0, n_x + 1), [&](const tbb::blocked_range<int>& r) {
        for (int i = r.begin(); i != r.end(); ++i) {
            for (int j = 0; j < n_theta; ++j) {
                mesh.vertices[static_cast<std::size_t>(i) * n_theta + j] =
                    model.SurfacePoint(wall, i * step_x, j * step_theta).cast<float>();
            }
        }
    });

    const auto vertex = [n_theta](int i, int j) { return i * n_theta + (j % n_theta); };
    const bool outer = wall == Wall::kOuter;
    const bool has_holes = std::any_of(model.holes().begin(), model.holes().end(),
                                       [wall](const SynthHole& h) { return h.wall == wall; });
    // A triangle is cut only when all three corners lie in a hole. Holes are discs in (x, arc)
    // and so convex: every point outside a hole then stays covered by the mesh, and a run on the
    // exact mesh has no missing pixel outside the true holes (only a rim of less than one mesh
    // cell inside a hole stays meshed).
    std::vector<char> in_hole(has_holes ? mesh.vertices.size() : 0, 0);
    if (has_holes) {
        tbb::parallel_for(tbb::blocked_range<int>(0, n_x + 1), [&](const tbb::blocked_range<int>& r) {
            for (int i = r.begin(); i != r.end(); ++i) {
                for (int j = 0; j < n_theta; ++j) {
                    in_hole[vertex(i, j)] = model.InHole(i * step_x, j * step_theta, wall);
                }
            }
        });
    }
    std::vector<bool> used(has_holes ? mesh.vertices.size() : 0, false);
    mesh.triangles.reserve(static_cast<std::size_t>(2) * n_x * n_theta);
    const auto add = [&](int a, int b, int c) {
        if (has_holes) {
            if (in_hole[a] && in_hole[b] && in_hole[c]) return;
            used[a] = used[b] = used[c] = true;
        }
        mesh.triangles.emplace_back(a, b, c);
    };
    for (int i = 0; i < n_x; ++i) {
        for (int j = 0; j < n_theta; ++j) {
            const int a = vertex(i, j), b = vertex(i + 1, j), c = vertex(i + 1, j + 1),
                      d = vertex(i, j + 1);
            // Counter-clockwise (a, b, c) faces the axis (∂x × ∂θ points inward), so the outer
            // wall takes the reverse winding.
            if (outer) {
                add(a, c, b);
                add(a, d, c);
            } else {
                add(a, b, c);
                add(a, c, d);
            }
        }
    }
    if (!has_holes) return mesh;

    std::vector<int> remap(mesh.vertices.size(), -1);
    std::size_t kept = 0;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        if (!used[v]) continue;
        remap[v] = static_cast<int>(kept);
        mesh.vertices[kept++] = mesh.vertices[v];
    }
    mesh.vertices.resize(kept);
    for (Eigen::Vector3i& t : mesh.triangles) t = {remap[t[0]], remap[t[1]], remap[t[2]]};
    return mesh;
}

ThicknessMap TruthMap(const PipeModel& model, const MapGrid& grid) {
    ValidateGrid(grid, "synth: truth map grid");
    ThicknessMap map = ThicknessMap::Empty(grid, /*with_radii=*/true);
    map.hole_mask.assign(grid.size(), 0);
    tbb::parallel_for(tbb::blocked_range<int>(0, grid.n_x), [&](const tbb::blocked_range<int>& r) {
        for (int i = r.begin(); i != r.end(); ++i) {
            const double x = grid.X(i);
            for (int j = 0; j < grid.n_theta; ++j) {
                const double theta = grid.Theta(j);
                const double outer = model.OuterRadius(x, theta);
                const double inner = model.InnerRadius(x, theta);
                const std::size_t k = grid.Index(i, j);
                map.outer_radius[k] = static_cast<float>(outer);
                map.inner_radius[k] = static_cast<float>(inner);
                map.thickness[k] = static_cast<float>(outer - inner);
                map.hole_mask[k] =
                    model.InHole(x, theta, Wall::kOuter) || model.InHole(x, theta, Wall::kInner);
            }
        }
    });
    map.metadata["units"] = "mm";
    map.metadata["source"] = "synth";
    map.metadata["truth"] = "analytic";
    return map;
}

}  // namespace pipewall
