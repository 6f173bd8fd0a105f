#include "pipewall/stream/frame.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "stream/detail/depth_code.h"
#include "stream/detail/pixel.h"

namespace pipewall {

namespace {

using detail::IsFinite;
using detail::kNaN;

// Least-squares line value = slope × ratio + offset.
std::pair<double, double> FitLine(const std::vector<std::pair<double, double>>& samples) {
    double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (const auto& [x, y] : samples) {
        n += 1;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    const double denominator = n * sxx - sx * sx;
    if (n < 2 || !(std::abs(denominator) > 0)) return {0.0, 0.0};
    const double slope = (n * sxy - sx * sy) / denominator;
    return {slope, (sy - slope * sx) / n};
}

std::string ReadXmlField(const std::string& text, std::size_t from, const std::string& tag,
                         const std::string& path) {
    const std::string open = "<" + tag + ">";
    const std::size_t begin = text.find(open, from);
    const std::size_t end = begin == std::string::npos ? begin : text.find("</" + tag + ">", begin);
    if (begin == std::string::npos || end == std::string::npos) {
        throw IoError(path + ": intrinsics field <depth><" + tag + "> missing, got none");
    }
    return text.substr(begin + open.size(), end - begin - open.size());
}

}  // namespace

void CameraIntrinsics::Validate() const {
    const auto fail = [](const char* what, double value) {
        std::ostringstream message;
        message << "stream.intrinsics: " << what << ", got " << value;
        throw ConfigError(message.str());
    };
    if (!(fx > 0.0) || !std::isfinite(fx)) fail("fx must be > 0", fx);
    if (!(fy > 0.0) || !std::isfinite(fy)) fail("fy must be > 0", fy);
    if (!std::isfinite(cx)) fail("cx must be finite", cx);
    if (!std::isfinite(cy)) fail("cy must be finite", cy);
}

std::size_t Frame::CountValid() const {
    std::size_t count = 0;
    for (const auto& p : points) count += IsFinite(p);
    return count;
}

Frame BackProject(const DepthImage& depth, const CameraIntrinsics& intrinsics, float depth_scale) {
    intrinsics.Validate();
    Frame frame;
    frame.width = depth.width;
    frame.height = depth.height;
    frame.organized = true;
    frame.intrinsics = intrinsics;
    frame.points.resize(depth.depth_mm.size());
    const float inverse_fx = static_cast<float>(1.0 / intrinsics.fx);
    const float inverse_fy = static_cast<float>(1.0 / intrinsics.fy);
    for (int v = 0; v < depth.height; ++v) {
        const float ray_y = (static_cast<float>(v) - static_cast<float>(intrinsics.cy)) * inverse_fy;
        for (int u = 0; u < depth.width; ++u) {
            const std::size_t i = std::size_t(v) * depth.width + u;
            const std::uint16_t d = depth.depth_mm[i];
            if (d == 0) {
                frame.points[i] = Eigen::Vector3f::Constant(kNaN);
                continue;
            }
            const float z = static_cast<float>(d) * depth_scale;
            const float ray_x =
                (static_cast<float>(u) - static_cast<float>(intrinsics.cx)) * inverse_fx;
            frame.points[i] = Eigen::Vector3f(ray_x * z, ray_y * z, z);
        }
    }
    return frame;
}

DepthImage ToDepthImage(const Frame& frame) {
    if (!frame.organized) {
        throw InputError("stream.frame: a depth image needs an organized frame, got " +
                         std::to_string(frame.points.size()) + " unorganized points");
    }
    DepthImage depth;
    depth.width = frame.width;
    depth.height = frame.height;
    depth.depth_mm.resize(frame.points.size());
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        depth.depth_mm[i] = detail::DepthCodeOf(frame.points[i]);
    }
    return depth;
}

PointCloud ToPointCloud(const Frame& frame) {
    PointCloud cloud;
    cloud.points.reserve(frame.points.size());
    for (const auto& p : frame.points) {
        if (IsFinite(p)) cloud.points.push_back(p);
    }
    return cloud;
}

CameraIntrinsics ReadIntrinsicsXml(const std::string& path) {
    std::ifstream file(path);
    if (!file) throw IoError(path + ": cannot open intrinsics XML, got no such file");
    std::stringstream buffer;
    buffer << file.rdbuf();
    const std::string text = buffer.str();
    const std::size_t depth = text.find("<depth>");
    if (depth == std::string::npos) throw IoError(path + ": no <depth> element, got none");
    const auto number = [&](const std::string& tag) {
        const std::string value = ReadXmlField(text, depth, tag, path);
        try {
            return std::stod(value);
        } catch (const std::exception&) {
            throw IoError(path + ": <" + tag + "> is not a number, got \"" + value + "\"");
        }
    };
    CameraIntrinsics intrinsics;
    intrinsics.fx = number("focal_length_x");
    intrinsics.fy = number("focal_length_y");
    intrinsics.cx = number("principal_point_x");
    intrinsics.cy = number("principal_point_y");
    intrinsics.Validate();
    return intrinsics;
}

Frame ReadOrganizedPcd(const std::string& path) {
    const OrganizedPointCloud cloud = ReadOrganizedPointCloud(path);
    if (cloud.height <= 1) {
        throw InputError(path + ": not an organized PCD, got height " +
                         std::to_string(cloud.height));
    }
    if (cloud.width > std::size_t(std::numeric_limits<int>::max()) ||
        cloud.height > std::size_t(std::numeric_limits<int>::max())) {
        throw InputError(path + ": a frame of " + std::to_string(cloud.width) + " x " +
                         std::to_string(cloud.height) + " pixels is beyond any depth camera's");
    }
    Frame frame;
    frame.width = static_cast<int>(cloud.width);
    frame.height = static_cast<int>(cloud.height);
    frame.organized = true;
    frame.points.resize(cloud.points.size());
    std::vector<std::pair<double, double>> along_u, along_v;
    for (int v = 0; v < frame.height; ++v) {
        for (int u = 0; u < frame.width; ++u) {
            const std::size_t i = std::size_t(v) * frame.width + u;
            const Eigen::Vector3f& q = cloud.points[i];
            if (!IsFinite(q) || !(q.z() > 0.0f)) {
                frame.points[i] = Eigen::Vector3f::Constant(kNaN);
                continue;
            }
            frame.points[i] = q * 1000.0f;
            along_u.emplace_back(double(q.x()) / q.z(), u);
            along_v.emplace_back(double(q.y()) / q.z(), v);
        }
    }
    const auto [fx, cx] = FitLine(along_u);
    const auto [fy, cy] = FitLine(along_v);
    frame.intrinsics = CameraIntrinsics{fx, fy, cx, cy};
    frame.intrinsics.Validate();
    return frame;
}

Frame ReadFrame(const std::string& path) {
    const std::filesystem::path file(path);
    std::string extension = file.extension().string();
    for (auto& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (extension == ".pcd") return ReadOrganizedPcd(path);
    std::string stem = file.stem().string();
    const std::string suffix = "_depth";
    if (stem.size() > suffix.size() && stem.compare(stem.size() - suffix.size(), suffix.size(),
                                                    suffix) == 0) {
        stem.resize(stem.size() - suffix.size());
    }
    const std::filesystem::path xml = file.parent_path() / (stem + "_intrinsics.xml");
    const CameraIntrinsics intrinsics =
        std::filesystem::exists(xml) ? ReadIntrinsicsXml(xml.string()) : CameraIntrinsics{};
    return BackProject(ReadDepthImage(path), intrinsics);
}

double MaxPixelDeviation(const Frame& frame) {
    double deviation = 0.0;
    if (!frame.organized) return deviation;
    const CameraIntrinsics& k = frame.intrinsics;
    for (int v = 0; v < frame.height; ++v) {
        for (int u = 0; u < frame.width; ++u) {
            const Eigen::Vector3f& p = frame.points[std::size_t(v) * frame.width + u];
            if (!IsFinite(p) || !(p.z() > 0.0f)) continue;
            const double du = k.fx * p.x() / p.z() + k.cx - u;
            const double dv = k.fy * p.y() / p.z() + k.cy - v;
            deviation = std::max({deviation, std::abs(du), std::abs(dv)});
        }
    }
    return deviation;
}

}  // namespace pipewall
