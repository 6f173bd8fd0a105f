#include "pipewall/io/point_cloud_io.h"

#include <array>

#include "io/detail/extension.h"
#include "io/detail/geometry_checks.h"
#include "io/detail/mapped_file.h"
#include "io/detail/pcd_format.h"
#include "io/detail/ply_format.h"
#include "io/detail/recentring.h"
#include "io/detail/text_parse.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

// Text clouds: one point a line, "x y z" or "x y z nx ny nz".
PointCloud ReadTextCloud(const std::string& path, detail::PointRecentring& recentring) {
    const detail::MappedFile file(path);
    detail::LineCursor lines(file.bytes());
    PointCloud cloud;
    std::size_t columns = 0;
    bool header_allowed = true;
    std::string_view line, token;
    while (lines.Next(line)) {
        line = line.substr(0, line.find('#'));
        if (detail::IsBlank(line)) continue;
        const auto where = [&] { return path + ": line " + std::to_string(lines.line_number()); };
        detail::TokenCursor tokens(line, " \t,;");
        std::array<double, 6> values{};
        std::size_t count = 0;
        std::string_view malformed;
        while (tokens.Next(token)) {
            double value = 0.0;
            if (!detail::ParseDouble(token, value)) {
                if (malformed.empty()) malformed = token;
            } else if (count < values.size()) {
                values[count] = value;
            }
            ++count;
        }
        if (!malformed.empty()) {
            // The first line may name the columns ("x,y,z").
            if (header_allowed) {
                header_allowed = false;
                continue;
            }
            throw IoError(where() + ": malformed number " + detail::Quoted(malformed));
        }
        header_allowed = false;
        if (count != 3 && count != 6) {
            throw IoError(where() + ": expected 3 or 6 numbers, got " + std::to_string(count));
        }
        if (columns == 0) columns = count;
        if (count != columns) {
            throw IoError(where() + ": " + std::to_string(count) +
                          " numbers, but earlier lines have " + std::to_string(columns));
        }
        const auto vector_at = [&](std::size_t first) {
            return Eigen::Vector3f(static_cast<float>(values[first]),
                                   static_cast<float>(values[first + 1]),
                                   static_cast<float>(values[first + 2]));
        };
        cloud.points.push_back(recentring.Apply(values[0], values[1], values[2]));
        if (columns == 6) cloud.normals.push_back(vector_at(3));
    }
    detail::CheckFinite(path, cloud.points, "point");
    detail::NormalizeNormals(path, cloud.normals);
    return cloud;
}

PointCloud ReadPlyCloud(const std::string& path, detail::PointRecentring& recentring) {
    detail::PlyGeometry ply = detail::ReadPly(path, /*read_faces=*/false, recentring.enabled());
    recentring.SetOrigin(ply.origin);
    PointCloud cloud;
    cloud.points = std::move(ply.vertices);
    cloud.normals = std::move(ply.normals);
    detail::CheckFinite(path, cloud.points, "vertex");
    detail::NormalizeNormals(path, cloud.normals);
    return cloud;
}

PlacedPointCloud ReadCloud(const std::string& path, bool recentre) {
    const std::string extension = detail::LowercaseExtension(path);
    detail::PointRecentring recentring(recentre);
    PlacedPointCloud placed;
    if (extension == ".ply") {
        placed.cloud = ReadPlyCloud(path, recentring);
    } else if (extension == ".pcd") {
        placed.cloud = detail::ReadPcd(path, recentre ? &placed.origin : nullptr);
    } else if (extension == ".xyz" || extension == ".txt" || extension == ".csv") {
        placed.cloud = ReadTextCloud(path, recentring);
    } else {
        throw IoError(path + ": unsupported point cloud extension '" + extension +
                      "' (expected .ply, .pcd, .xyz, .txt or .csv)");
    }
    if (extension != ".pcd") placed.origin = recentring.origin();
    if (placed.cloud.empty()) throw InputError(path + ": the file holds no points");
    return placed;
}

}  // namespace

PointCloud ReadPointCloud(const std::string& path) { return ReadCloud(path, false).cloud; }

PlacedPointCloud ReadPlacedPointCloud(const std::string& path) { return ReadCloud(path, true); }

void WritePlacedPointCloud(const std::string& path, const PlacedPointCloud& placed) {
    if (detail::LowercaseExtension(path) != ".ply") {
        throw IoError(path + ": a placed point cloud is written as .ply (double coordinates)");
    }
    detail::WritePlyDoubles(path, placed.cloud.points, placed.origin);
}

void WritePointCloud(const std::string& path, const PointCloud& cloud) {
    if (!cloud.normals.empty() && cloud.normals.size() != cloud.points.size()) {
        throw InputError(path + ": the cloud has " + std::to_string(cloud.normals.size()) +
                         " normals for " + std::to_string(cloud.points.size()) + " points");
    }
    const std::string extension = detail::LowercaseExtension(path);
    if (extension == ".ply") {
        detail::WritePly(path, cloud.points, cloud.normals, nullptr);
    } else if (extension == ".pcd") {
        detail::WritePcd(path, cloud);
    } else {
        throw IoError(path + ": unsupported point cloud extension '" + extension +
                      "' for writing (expected .ply or .pcd)");
    }
}

OrganizedPointCloud ReadOrganizedPointCloud(const std::string& path) {
    const std::string extension = detail::LowercaseExtension(path);
    if (extension != ".pcd") {
        throw IoError(path + ": an organized point cloud must be a .pcd, got '" + extension + "'");
    }
    return detail::ReadOrganizedPcd(path);
}

}  // namespace pipewall
