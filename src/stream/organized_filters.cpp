#include "pipewall/stream/organized_filters.h"

#include <pcl/filters/passthrough.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include "filters/detail/kd_tree.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// Largest half-width of a pixel window; beyond it a k-d tree answers (a 65 × 65 window costs
// as much as a tree query on a Kinect frame).
constexpr int kMaxWindow = 32;

bool IsFinite(const Eigen::Vector3f& p) { return p.allFinite(); }

// FLANN's / nanoflann's L2_Simple: (a - b)² summed in float in x, y, z order.
float SquaredDistance(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
    float sum = dx * dx;
    sum += dy * dy;
    sum += dz * dz;
    return sum;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Pixel half-width a window around p needs to contain every point within 3D distance d of p
// (see FilterFrame); infinite when d >= z_p.
double WindowBound(const Eigen::Vector3f& p, double d, const CameraIntrinsics& k,
                   double deviation) {
    const double z = p.z();
    d = d * (1.0 + 1e-6) + 1e-6;  // float rounding of the distances and of the projection
    if (!(d < z)) return std::numeric_limits<double>::infinity();
    const double scale = d / ((z - d) * z);
    const double bound_u = k.fx * scale * std::hypot(double(p.x()), z);
    const double bound_v = k.fy * scale * std::hypot(double(p.y()), z);
    return std::max(bound_u, bound_v) + 2.0 * deviation;
}

// The finite points of an organized frame with their pixel → compact index map, and a k-d tree
// built the first time a point needs one.
class FrameIndex {
   public:
    explicit FrameIndex(const Frame& frame) : compact_(frame.points.size(), -1) {
        for (std::size_t i = 0; i < frame.points.size(); ++i) {
            if (!IsFinite(frame.points[i])) continue;
            compact_[i] = static_cast<std::int32_t>(cloud_.points.size());
            cloud_.points.push_back(frame.points[i]);
        }
    }
    const PointCloud& cloud() const { return cloud_; }
    std::int32_t compact(std::size_t pixel) const { return compact_[pixel]; }
    const detail::PointTree& tree() {
        if (!tree_) tree_ = std::make_unique<detail::PointTree>(cloud_);
        return *tree_;
    }

   private:
    std::vector<std::int32_t> compact_;
    PointCloud cloud_;
    std::unique_ptr<detail::PointTree> tree_;
};

FrameFilterResult StartResult(const Frame& frame) {
    FrameFilterResult result;
    result.frame.camera_id = frame.camera_id;
    result.frame.sequence = frame.sequence;
    result.frame.capture_ns = frame.capture_ns;
    result.frame.intrinsics = frame.intrinsics;
    result.frame.pose = frame.pose;
    result.points_in = frame.CountValid();
    if (result.points_in == 0) {
        throw InputError("stream.filter: the frame has no finite point, got " +
                         std::to_string(frame.points.size()) + " invalid pixels");
    }
    return result;
}

// Organized output: the input with the pixels where keep(pixel) is false set to NaN.
template <class Keep>
void MaskFrame(const Frame& frame, FrameFilterResult& result, Keep keep) {
    result.frame.width = frame.width;
    result.frame.height = frame.height;
    result.frame.organized = frame.organized;
    result.frame.points = frame.points;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        if (!IsFinite(frame.points[i])) continue;
        if (keep(i)) {
            ++result.points_out;
        } else {
            result.frame.points[i] = Eigen::Vector3f::Constant(kNaN);
        }
    }
    if (!frame.organized) {
        auto& points = result.frame.points;
        points.erase(std::remove_if(points.begin(), points.end(),
                                    [](const Eigen::Vector3f& p) { return !IsFinite(p); }),
                     points.end());
        result.frame.width = static_cast<int>(points.size());
        result.frame.height = 1;
    }
}

void SetUnorganized(FrameFilterResult& result, std::vector<Eigen::Vector3f> points) {
    result.frame.organized = false;
    result.frame.width = static_cast<int>(points.size());
    result.frame.height = 1;
    result.points_out = points.size();
    result.frame.points = std::move(points);
}

double FieldValue(const Eigen::Vector3f& p, PassThroughField field) {
    switch (field) {
        case PassThroughField::kX: return p.x();
        case PassThroughField::kY: return p.y();
        case PassThroughField::kZ: return p.z();
        case PassThroughField::kRadius: return std::hypot(double(p.y()), double(p.z()));
    }
    return 0.0;
}

// Selection of the unorganized pipewall filters, mapped back to pixels.
template <class Run>
void SelectThroughCloud(const Frame& frame, FrameFilterResult& result, Run run) {
    const FrameIndex index(frame);
    std::vector<std::uint8_t> keep(index.cloud().size(), 0);
    try {
        for (std::uint32_t i : run(index.cloud()).kept_indices) keep[i] = 1;
    } catch (const InputError&) {
        // "every point was removed" is a valid stream frame; other input errors were ruled out.
    }
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[index.compact(pixel)] != 0; });
}

void RunStatisticalOrganized(const Frame& frame, const StatisticalOutlierParams& params,
                             FrameFilterResult& result) {
    FrameIndex index(frame);
    const std::size_t n = index.cloud().size();
    const std::size_t k = static_cast<std::size_t>(params.mean_k) + 1;
    if (n < k) {
        throw InputError("stream.filter.sor: need more than mean_k = " +
                         std::to_string(params.mean_k) + " points, got " + std::to_string(n));
    }
    const double deviation = MaxPixelDeviation(frame);
    const int width = frame.width, height = frame.height;
    std::vector<float> mean_distance(n);
    std::vector<float> candidates;
    std::vector<std::uint32_t> tree_index(k);
    std::vector<float> tree_squared(k);
    int w = std::max(1, static_cast<int>(std::ceil((std::sqrt(double(k)) - 1.0) / 2.0)) + 1);
    for (int v = 0; v < height; ++v) {
        for (int u = 0; u < width; ++u) {
            const std::size_t pixel = std::size_t(v) * width + u;
            const std::int32_t c = index.compact(pixel);
            if (c < 0) continue;
            const Eigen::Vector3f& p = frame.points[pixel];
            // Start from the window the previous point needed: neighbours need similar ones.
            w = std::clamp(w - 1, 1, kMaxWindow);
            bool settled = false;
            while (true) {
                candidates.clear();
                for (int y = std::max(0, v - w); y <= std::min(height - 1, v + w); ++y) {
                    const Eigen::Vector3f* row = frame.points.data() + std::size_t(y) * width;
                    for (int x = std::max(0, u - w); x <= std::min(width - 1, u + w); ++x) {
                        if (IsFinite(row[x])) candidates.push_back(SquaredDistance(p, row[x]));
                    }
                }
                const bool whole_image = u - w <= 0 && v - w <= 0 && u + w >= width - 1 &&
                                         v + w >= height - 1;
                double needed = kMaxWindow + 1;
                if (candidates.size() >= k) {
                    std::nth_element(candidates.begin(), candidates.begin() + (k - 1),
                                     candidates.end());
                    std::sort(candidates.begin(), candidates.begin() + (k - 1));
                    needed = WindowBound(p, std::sqrt(double(candidates[k - 1])), frame.intrinsics,
                                         deviation);
                    if (needed <= w || whole_image) {
                        settled = true;
                        break;
                    }
                }
                if (whole_image || w >= kMaxWindow) break;
                w = std::min(kMaxWindow, std::max(w + 1, static_cast<int>(std::ceil(needed))));
            }
            if (!settled) {
                ++result.tree_fallbacks;
                index.tree().Nearest(p, k, tree_index.data(), tree_squared.data());
                candidates.assign(tree_squared.begin(), tree_squared.end());
            }
            double sum = 0.0;
            for (std::size_t j = 1; j < k; ++j) sum += std::sqrt(double(candidates[j]));
            mean_distance[c] = static_cast<float>(sum / params.mean_k);
        }
    }
    // Threshold exactly as RemoveStatisticalOutliers (and PCL) computes it.
    double sum = 0.0, squared_sum = 0.0;
    for (float d : mean_distance) {
        const float square = d * d;
        sum += d;
        squared_sum += square;
    }
    const double count = static_cast<double>(n);
    const double variance = (squared_sum - sum * sum / count) / (count - 1.0);
    const double threshold = sum / count + params.multiplier * std::sqrt(variance);
    MaskFrame(frame, result, [&](std::size_t pixel) {
        return !(mean_distance[index.compact(pixel)] > threshold);
    });
}

void RunRadiusOrganized(const Frame& frame, const RadiusOutlierParams& params,
                        FrameFilterResult& result) {
    FrameIndex index(frame);
    const double deviation = MaxPixelDeviation(frame);
    const int width = frame.width, height = frame.height;
    const std::size_t k = static_cast<std::size_t>(params.min_neighbors) + 1;
    const double squared_radius = params.radius * params.radius;
    std::vector<std::uint8_t> keep(frame.points.size(), 0);
    std::vector<std::uint32_t> tree_index(k);
    std::vector<float> tree_squared(k);
    for (int v = 0; v < height; ++v) {
        for (int u = 0; u < width; ++u) {
            const std::size_t pixel = std::size_t(v) * width + u;
            if (index.compact(pixel) < 0) continue;
            const Eigen::Vector3f& p = frame.points[pixel];
            const double needed = WindowBound(p, params.radius, frame.intrinsics, deviation);
            const bool bounded = needed <= kMaxWindow;
            const int last_ring = bounded ? static_cast<int>(std::ceil(needed)) : kMaxWindow;
            std::size_t count = 0;
            const auto visit = [&](int x, int y) {
                const Eigen::Vector3f& q = frame.points[std::size_t(y) * width + x];
                if (IsFinite(q) && !(squared_radius < double(SquaredDistance(p, q)))) ++count;
            };
            // Rings of growing Chebyshev radius: inliers stop after a few.
            for (int ring = 0; ring <= last_ring && count < k; ++ring) {
                const int top = v - ring, bottom = v + ring, left = u - ring, right = u + ring;
                if (ring == 0) {
                    visit(u, v);
                    continue;
                }
                for (int x = std::max(0, left); x <= std::min(width - 1, right); ++x) {
                    if (top >= 0) visit(x, top);
                    if (bottom < height) visit(x, bottom);
                }
                for (int y = std::max(0, top + 1); y <= std::min(height - 1, bottom - 1); ++y) {
                    if (left >= 0) visit(left, y);
                    if (right < width) visit(right, y);
                }
            }
            if (count >= k) {
                keep[pixel] = 1;
            } else if (!bounded) {
                ++result.tree_fallbacks;
                const std::size_t found =
                    index.tree().Nearest(p, k, tree_index.data(), tree_squared.data());
                keep[pixel] = found == k && !(squared_radius < double(tree_squared[k - 1]));
            }
        }
    }
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[pixel] != 0; });
}

pcl::PointCloud<pcl::PointXYZ> ToPcl(const PointCloud& cloud) {
    pcl::PointCloud<pcl::PointXYZ> out;
    out.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        out[i] = pcl::PointXYZ(cloud.points[i].x(), cloud.points[i].y(), cloud.points[i].z());
    }
    out.width = static_cast<std::uint32_t>(cloud.size());
    out.height = 1;
    out.is_dense = true;
    return out;
}

// PCL filters on the finite points (a dense cloud, so PCL searches a k-d tree, not its
// approximate OrganizedNeighbor).
void RunPcl(const Frame& frame, const FrameFilterParams& params, FrameFilterResult& result) {
    const FrameIndex index(frame);
    const auto input = ToPcl(index.cloud()).makeShared();
    if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        const Aabb box = BoundsOf(index.cloud().points);
        const double inverse = 1.0 / voxel->leaf_size;
        double cells = 1.0;
        for (int axis = 0; axis < 3; ++axis) {
            cells *= std::floor((box.max[axis] - box.min[axis]) * inverse) + 1.0;
        }
        if (cells > double(std::numeric_limits<std::int32_t>::max())) {
            std::ostringstream message;
            message << "stream.filter.voxelgrid: PCL's voxel indices overflow 32 bits (it would "
                       "return the cloud unfiltered), got "
                    << cells << " cells";
            throw InputError(message.str());
        }
        pcl::VoxelGrid<pcl::PointXYZ> grid;
        grid.setInputCloud(input);
        const float leaf = static_cast<float>(voxel->leaf_size);
        grid.setLeafSize(leaf, leaf, leaf);
        pcl::PointCloud<pcl::PointXYZ> out;
        grid.filter(out);
        std::vector<Eigen::Vector3f> points;
        points.reserve(out.size());
        for (const auto& q : out.points) points.emplace_back(q.x, q.y, q.z);
        SetUnorganized(result, std::move(points));
        return;
    }
    pcl::Indices kept;
    if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        if (pass->field == PassThroughField::kRadius) {
            throw ConfigError("stream.filter.passthrough: PCL has no radius field, got radius");
        }
        pcl::PassThrough<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setFilterFieldName(pass->field == PassThroughField::kX   ? "x"
                                  : pass->field == PassThroughField::kY ? "y"
                                                                        : "z");
        filter.setFilterLimits(static_cast<float>(pass->min), static_cast<float>(pass->max));
        filter.setNegative(pass->negative);
        filter.filter(kept);
    } else if (const auto* sor = std::get_if<StatisticalOutlierParams>(&params)) {
        pcl::StatisticalOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setMeanK(sor->mean_k);
        filter.setStddevMulThresh(sor->multiplier);
        filter.filter(kept);
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        pcl::RadiusOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setRadiusSearch(ror->radius);
        filter.setMinNeighborsInRadius(ror->min_neighbors);
        filter.filter(kept);
    }
    std::vector<std::uint8_t> keep(index.cloud().size(), 0);
    for (const auto i : kept) keep[static_cast<std::size_t>(i)] = 1;
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[index.compact(pixel)] != 0; });
}

void ValidateFrameFilter(const FrameFilterParams& params) {
    if (const auto* sor = std::get_if<StatisticalOutlierParams>(&params)) {
        sor->Validate();
        if (sor->mean_k <= 0) {
            throw ConfigError("stream.filter.sor: mean_k must be > 0, got " +
                              std::to_string(sor->mean_k));
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        ror->Validate();
        if (!(ror->radius > 0.0)) {
            std::ostringstream message;
            message << "stream.filter.ror: radius must be > 0, got " << ror->radius;
            throw ConfigError(message.str());
        }
    } else {
        std::visit([](const auto& p) { p.Validate(); }, params);
    }
}

double ParseNumber(const std::string& text, const std::string& spec) {
    try {
        std::size_t used = 0;
        const double value = std::stod(text, &used);
        if (used == text.size()) return value;
    } catch (const std::exception&) {
    }
    throw ConfigError("stream.filter: \"" + text + "\" is not a number, got \"" + spec + "\"");
}

}  // namespace

FrameFilterResult FilterFrame(const Frame& frame, const FrameFilterParams& params,
                              FilterImplementation implementation) {
    const auto start = std::chrono::steady_clock::now();
    ValidateFrameFilter(params);
    FrameFilterResult result = StartResult(frame);
    if (implementation == FilterImplementation::kPcl) {
        RunPcl(frame, params, result);
    } else if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        MaskFrame(frame, result, [&](std::size_t pixel) {
            const double value = FieldValue(frame.points[pixel], pass->field);
            return (value >= pass->min && value <= pass->max) != pass->negative;
        });
    } else if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        SetUnorganized(result, VoxelDownsample(ToPointCloud(frame), *voxel).cloud.points);
    } else if (const auto* sor = std::get_if<StatisticalOutlierParams>(&params)) {
        if (frame.organized) {
            RunStatisticalOrganized(frame, *sor, result);
        } else {
            SelectThroughCloud(frame, result,
                               [&](const PointCloud& c) { return RemoveStatisticalOutliers(c, *sor); });
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        if (frame.organized) {
            RunRadiusOrganized(frame, *ror, result);
        } else {
            SelectThroughCloud(frame, result,
                               [&](const PointCloud& c) { return RemoveRadiusOutliers(c, *ror); });
        }
    }
    result.seconds = SecondsSince(start);
    return result;
}

std::string FrameFilterName(const FrameFilterParams& params) {
    switch (params.index()) {
        case 0: return "passthrough";
        case 1: return "voxelgrid";
        case 2: return "sor";
        default: return "ror";
    }
}

FrameFilterParams ParseFrameFilter(const std::string& spec) {
    std::vector<std::string> parts;
    std::stringstream stream(spec);
    for (std::string part; std::getline(stream, part, ':');) parts.push_back(part);
    const auto expect = [&](std::size_t count, const char* form) {
        if (parts.size() != count) {
            throw ConfigError(std::string("stream.filter: expected ") + form + ", got \"" + spec +
                              "\"");
        }
    };
    if (parts.empty()) throw ConfigError("stream.filter: empty filter spec, got \"\"");
    FrameFilterParams params;
    if (parts[0] == "passthrough") {
        expect(4, "passthrough:<x|y|z>:<min>:<max>");
        PassThroughParams pass;
        if (parts[1] == "x") {
            pass.field = PassThroughField::kX;
        } else if (parts[1] == "y") {
            pass.field = PassThroughField::kY;
        } else if (parts[1] == "z") {
            pass.field = PassThroughField::kZ;
        } else {
            throw ConfigError("stream.filter: passthrough field must be x, y or z, got \"" +
                              parts[1] + "\"");
        }
        pass.min = ParseNumber(parts[2], spec);
        pass.max = ParseNumber(parts[3], spec);
        params = pass;
    } else if (parts[0] == "voxelgrid") {
        expect(2, "voxelgrid:<leaf>");
        params = VoxelGridParams{ParseNumber(parts[1], spec)};
    } else if (parts[0] == "sor") {
        expect(3, "sor:<K>:<m>");
        StatisticalOutlierParams sor;
        sor.mean_k = static_cast<int>(ParseNumber(parts[1], spec));
        sor.multiplier = ParseNumber(parts[2], spec);
        params = sor;
    } else if (parts[0] == "ror") {
        expect(3, "ror:<r>:<K>");
        RadiusOutlierParams ror;
        ror.radius = ParseNumber(parts[1], spec);
        ror.min_neighbors = static_cast<int>(ParseNumber(parts[2], spec));
        params = ror;
    } else {
        throw ConfigError("stream.filter: unknown filter (passthrough, voxelgrid, sor, ror), got \"" +
                          parts[0] + "\"");
    }
    ValidateFrameFilter(params);
    return params;
}

}  // namespace pipewall
