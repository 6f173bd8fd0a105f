#include "pipewall/io/mesh_io.h"

#include <array>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <functional>
#include <unordered_map>

#include "io/detail/binary.h"
#include "io/detail/extension.h"
#include "io/detail/geometry_checks.h"
#include "io/detail/mapped_file.h"
#include "io/detail/ply_format.h"
#include "io/detail/recentring.h"
#include "io/detail/text_parse.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

// Tokens of a text file across line breaks, with the line each came from.
class TokenStream {
   public:
    explicit TokenStream(std::string_view text) : lines_(text) {}

    bool Next(std::string_view& token) {
        while (!tokens_.Next(token)) {
            std::string_view line;
            if (!lines_.Next(line)) return false;
            tokens_ = detail::TokenCursor(line);
        }
        return true;
    }
    void SkipRestOfLine() { tokens_ = detail::TokenCursor({}); }
    std::size_t line_number() const { return lines_.line_number(); }

   private:
    detail::LineCursor lines_;
    detail::TokenCursor tokens_{{}};
};

bool EqualsIgnoringCase(std::string_view a, std::string_view b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i) {
        if (std::tolower(static_cast<unsigned char>(a[i])) !=
            std::tolower(static_cast<unsigned char>(b[i]))) {
            return false;
        }
    }
    return true;
}

// STL stores every triangle's corners separately; identical positions become one vertex so that
// the mesh is indexed (and connected) like the other formats.
class VertexWelder {
   public:
    explicit VertexWelder(std::size_t expected_vertices) { index_of_.reserve(expected_vertices); }

    int Add(const Eigen::Vector3f& v, std::vector<Eigen::Vector3f>& vertices) {
        Key key;
        for (int a = 0; a < 3; ++a) {
            const float value = v[a] + 0.0f;  // -0 + 0 = +0: signed zeros weld together
            std::memcpy(&key[a], &value, sizeof(float));
        }
        const auto [it, inserted] = index_of_.try_emplace(key, static_cast<int>(vertices.size()));
        if (inserted) vertices.push_back(v);
        return it->second;
    }

   private:
    using Key = std::array<std::uint32_t, 3>;
    struct KeyHash {
        std::size_t operator()(const Key& key) const {
            std::uint64_t h = 0x9E3779B97F4A7C15ull;
            for (std::uint32_t part : key) h = (h ^ part) * 0x100000001B3ull + (h >> 29);
            return static_cast<std::size_t>(h);
        }
    };
    std::unordered_map<Key, int, KeyHash> index_of_;
};

void AddStlTriangle(const std::string& path, std::size_t index,
                    const std::array<Eigen::Vector3f, 3>& corners, VertexWelder& welder,
                    TriangleMesh& mesh) {
    Eigen::Vector3i triangle;
    for (int c = 0; c < 3; ++c) {
        if (!corners[c].allFinite())
            throw detail::NonFiniteError(path, "triangle", index, corners[c]);
        triangle[c] = welder.Add(corners[c], mesh.vertices);
    }
    mesh.triangles.push_back(triangle);
}

constexpr std::size_t kStlHeaderSize = 84;
constexpr std::size_t kStlRecordSize = 50;

TriangleMesh ReadBinaryStl(const std::string& path, std::string_view bytes) {
    if (bytes.size() < kStlHeaderSize) {
        throw IoError(path + ": truncated binary STL: " + std::to_string(bytes.size()) +
                      " bytes, the header alone needs " + std::to_string(kStlHeaderSize));
    }
    const auto count = detail::Load<std::uint32_t>(bytes.data() + 80, false);
    const std::size_t available = (bytes.size() - kStlHeaderSize) / kStlRecordSize;
    if (count > available) {
        throw IoError(path + ": truncated binary STL: expected " + std::to_string(count) +
                      " triangles, file ends after " + std::to_string(available));
    }
    const std::size_t extra = bytes.size() - kStlHeaderSize - count * kStlRecordSize;
    if (extra > 0) {
        throw IoError(path + ": " + std::to_string(extra) +
                      " bytes after the last triangle: the triangle count " +
                      std::to_string(count) + " does not match the data");
    }
    TriangleMesh mesh;
    mesh.triangles.reserve(count);
    VertexWelder welder(count);
    std::array<Eigen::Vector3f, 3> corners;
    for (std::size_t t = 0; t < count; ++t) {
        // Each record: normal (ignored, it is implied by the winding), three corners, attributes.
        const char* record = bytes.data() + kStlHeaderSize + t * kStlRecordSize + 12;
        for (int c = 0; c < 3; ++c) {
            for (int a = 0; a < 3; ++a) {
                corners[c][a] = detail::Load<float>(record + (3 * c + a) * sizeof(float), false);
            }
        }
        AddStlTriangle(path, t, corners, welder, mesh);
    }
    return mesh;
}

TriangleMesh ReadAsciiStl(const std::string& path, std::string_view bytes) {
    TokenStream tokens(bytes);
    TriangleMesh mesh;
    VertexWelder welder(bytes.size() / 200);
    std::string_view token;
    std::size_t facet = 0;
    const auto fail = [&](const std::string& what) {
        throw IoError(path + ": line " + std::to_string(tokens.line_number()) + ": " + what);
    };
    const auto expect = [&](std::string_view keyword) {
        if (!tokens.Next(token)) {
            throw IoError(path + ": truncated ascii STL: file ends inside facet " +
                          std::to_string(facet) + ", expected '" + std::string(keyword) + "'");
        }
        if (!EqualsIgnoringCase(token, keyword)) {
            fail("expected '" + std::string(keyword) + "' in facet " + std::to_string(facet) +
                 ", got " + detail::Quoted(token));
        }
    };
    const auto number = [&]() {
        if (!tokens.Next(token)) {
            throw IoError(path + ": truncated ascii STL: file ends inside facet " +
                          std::to_string(facet));
        }
        double value = 0.0;
        if (!detail::ParseDouble(token, value)) {
            fail("malformed number " + detail::Quoted(token) + " in facet " +
                 std::to_string(facet));
        }
        return static_cast<float>(value);
    };
    if (!tokens.Next(token) || !EqualsIgnoringCase(token, "solid")) {
        throw IoError(path + ": not an STL file: neither binary nor starting with 'solid'");
    }
    tokens.SkipRestOfLine();
    std::array<Eigen::Vector3f, 3> corners;
    while (true) {
        if (!tokens.Next(token)) {
            throw IoError(path + ": truncated ascii STL: no 'endsolid' after " +
                          std::to_string(facet) + " facets");
        }
        if (EqualsIgnoringCase(token, "endsolid")) {
            tokens.SkipRestOfLine();
            if (!tokens.Next(token)) break;
            // Some exporters write several solids into one file.
            if (!EqualsIgnoringCase(token, "solid"))
                fail("expected 'solid' after 'endsolid', got " + detail::Quoted(token));
            tokens.SkipRestOfLine();
            continue;
        }
        if (!EqualsIgnoringCase(token, "facet")) {
            fail("expected 'facet' or 'endsolid', got " + detail::Quoted(token));
        }
        expect("normal");
        for (int a = 0; a < 3; ++a) number();
        expect("outer");
        expect("loop");
        for (int c = 0; c < 3; ++c) {
            expect("vertex");
            for (int a = 0; a < 3; ++a) corners[c][a] = number();
        }
        expect("endloop");
        expect("endfacet");
        AddStlTriangle(path, facet, corners, welder, mesh);
        ++facet;
    }
    return mesh;
}

// Binary STL headers may themselves start with "solid", so the size formula decides first.
bool IsBinaryStl(std::string_view bytes) {
    if (bytes.size() >= kStlHeaderSize) {
        const auto count = detail::Load<std::uint32_t>(bytes.data() + 80, false);
        if (kStlHeaderSize + std::uint64_t{count} * kStlRecordSize == bytes.size()) return true;
    }
    const std::size_t start = bytes.find_first_not_of(" \t\r\n");
    if (start == std::string_view::npos || bytes.size() - start < 5) return true;
    const bool says_solid = EqualsIgnoringCase(bytes.substr(start, 5), "solid");
    const bool has_nul = bytes.substr(0, 512).find('\0') != std::string_view::npos;
    return !says_solid || has_nul;
}

TriangleMesh ReadStl(const std::string& path) {
    const detail::MappedFile file(path);
    return IsBinaryStl(file.bytes()) ? ReadBinaryStl(path, file.bytes())
                                     : ReadAsciiStl(path, file.bytes());
}

// One index of an OBJ face corner ("v", "v/vt", "v//vn", "v/vt/vn"): 1-based, or negative
// counting back from the last element defined so far.
int ResolveObjIndex(std::string_view text, std::size_t defined, const char* what,
                    const char* what_plural, const std::function<void(const std::string&)>& fail) {
    long long index = 0;
    if (!detail::ParseInteger(text, index)) fail("malformed face index " + detail::Quoted(text));
    const long long resolved = index > 0 ? index - 1 : static_cast<long long>(defined) + index;
    if (index == 0 || resolved < 0 || resolved >= static_cast<long long>(defined)) {
        fail("face refers to " + std::string(what) + " " + std::to_string(index) + ", but " +
             std::to_string(defined) + " " + what_plural + " are defined so far");
    }
    return static_cast<int>(resolved);
}

TriangleMesh ReadObj(const std::string& path, detail::PointRecentring& recentring) {
    const detail::MappedFile file(path);
    detail::LineCursor lines(file.bytes());
    TriangleMesh mesh;
    std::size_t texture_coordinates = 0, normals = 0;
    std::vector<int> polygon;
    std::string_view line, keyword, token;
    const std::function<void(const std::string&)> fail = [&](const std::string& what) {
        throw IoError(path + ": line " + std::to_string(lines.line_number()) + ": " + what);
    };
    // Numbers after the keyword; returns how many there were.
    const auto numbers = [&](detail::TokenCursor& tokens, std::array<double, 7>& values) {
        std::size_t count = 0;
        while (tokens.Next(token)) {
            double value = 0.0;
            if (!detail::ParseDouble(token, value))
                fail("malformed number " + detail::Quoted(token));
            if (count < values.size()) values[count] = value;
            ++count;
        }
        return count;
    };
    std::array<double, 7> values{};
    while (lines.Next(line)) {
        line = line.substr(0, line.find('#'));
        detail::TokenCursor tokens(line);
        if (!tokens.Next(keyword)) continue;
        if (keyword == "v") {
            // x y z, optionally w or an r g b colour.
            const std::size_t count = numbers(tokens, values);
            if (count < 3 || count > 7) {
                fail("a vertex needs 3 coordinates (up to 7 values), got " + std::to_string(count));
            }
            mesh.vertices.push_back(recentring.Apply(values[0], values[1], values[2]));
        } else if (keyword == "vt") {
            const std::size_t count = numbers(tokens, values);
            if (count < 1 || count > 3)
                fail("a texture coordinate needs 1 to 3 values, got " + std::to_string(count));
            ++texture_coordinates;
        } else if (keyword == "vn") {
            if (numbers(tokens, values) != 3) fail("a normal needs 3 values");
            ++normals;
        } else if (keyword == "f") {
            polygon.clear();
            while (tokens.Next(token)) {
                std::array<std::string_view, 3> parts{};
                std::size_t part_count = 0;
                for (std::string_view rest = token;; ++part_count) {
                    if (part_count == 3) fail("malformed face corner " + detail::Quoted(token));
                    const std::size_t slash = rest.find('/');
                    parts[part_count] = rest.substr(0, slash);
                    if (slash == std::string_view::npos) break;
                    rest.remove_prefix(slash + 1);
                }
                polygon.push_back(
                    ResolveObjIndex(parts[0], mesh.vertices.size(), "vertex", "vertices", fail));
                if (!parts[1].empty()) {
                    ResolveObjIndex(parts[1], texture_coordinates, "texture coordinate",
                                    "texture coordinates", fail);
                }
                if (!parts[2].empty())
                    ResolveObjIndex(parts[2], normals, "normal", "normals", fail);
            }
            if (polygon.size() < 3) {
                fail("a face needs at least 3 vertices, got " + std::to_string(polygon.size()));
            }
            detail::AppendFan(polygon.data(), polygon.size(), mesh.triangles);
        }
        // Groups, materials, smoothing groups, lines and points carry nothing we use.
    }
    return mesh;
}

TriangleMesh ReadPlyMesh(const std::string& path, detail::PointRecentring& recentring) {
    detail::PlyGeometry ply = detail::ReadPly(path, /*read_faces=*/true, recentring.enabled());
    recentring.SetOrigin(ply.origin);
    TriangleMesh mesh;
    mesh.vertices = std::move(ply.vertices);
    mesh.triangles = std::move(ply.triangles);
    return mesh;
}

[[noreturn]] void FailExtension(const std::string& path, const std::string& extension,
                                const char* kind, const char* expected) {
    throw IoError(path + ": unsupported " + kind + " extension '" + extension + "' (expected " +
                  expected + ")");
}

PlacedMesh ReadAnyMesh(const std::string& path, bool recentre) {
    const std::string extension = detail::LowercaseExtension(path);
    detail::PointRecentring recentring(recentre);
    PlacedMesh placed;
    if (extension == ".ply") {
        placed.mesh = ReadPlyMesh(path, recentring);
    } else if (extension == ".obj") {
        placed.mesh = ReadObj(path, recentring);
    } else if (extension == ".stl") {
        // STL holds float32 coordinates: their differences are exact floats.
        placed.mesh = ReadStl(path);
        recentring.ApplyInPlace(placed.mesh.vertices);
    } else {
        FailExtension(path, extension, "mesh", ".ply, .obj or .stl");
    }
    placed.origin = recentring.origin();
    detail::CheckFinite(path, placed.mesh.vertices, "vertex");
    if (placed.mesh.triangles.empty()) throw InputError(path + ": the file holds no faces");
    return placed;
}

}  // namespace

TriangleMesh ReadMesh(const std::string& path) { return ReadAnyMesh(path, false).mesh; }

PlacedMesh ReadPlacedMesh(const std::string& path) { return ReadAnyMesh(path, true); }

void WriteMesh(const std::string& path, const TriangleMesh& mesh) {
    const auto vertex_count = static_cast<long long>(mesh.vertices.size());
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        for (int c = 0; c < 3; ++c) {
            const int index = mesh.triangles[t][c];
            if (index < 0 || index >= vertex_count) {
                throw InputError(path + ": triangle " + std::to_string(t) + " indexes vertex " +
                                 std::to_string(index) + ", but the mesh has " +
                                 std::to_string(vertex_count) + " vertices");
            }
        }
    }
    detail::WritePly(path, mesh.vertices, {}, &mesh.triangles);
}

GeometryKind ProbeGeometryKind(const std::string& path) {
    const std::string extension = detail::LowercaseExtension(path);
    const bool mesh_format = extension == ".obj" || extension == ".stl";
    const bool cloud_format =
        extension == ".pcd" || extension == ".xyz" || extension == ".txt" || extension == ".csv";
    if (extension != ".ply" && !mesh_format && !cloud_format) {
        FailExtension(path, extension, "geometry", ".ply, .obj, .stl, .pcd, .xyz, .txt or .csv");
    }
    // Mapping touches no data pages; only a PLY header is actually read.
    const detail::MappedFile file(path);
    if (mesh_format) return GeometryKind::kMesh;
    if (cloud_format) return GeometryKind::kPointCloud;
    const detail::PlyHeader header = detail::ParsePlyHeader(path, file.bytes());
    const detail::PlyElement* face = header.Find("face");
    return face != nullptr && face->count > 0 ? GeometryKind::kMesh : GeometryKind::kPointCloud;
}

std::uint64_t ProbePointCount(const std::string& path) {
    ProbeGeometryKind(path);  // the extension and the file exist
    const std::string extension = detail::LowercaseExtension(path);
    const detail::MappedFile file(path);
    if (extension == ".ply") {
        // Held by name: Find points into the header (ASan found a temporary's freed element).
        const detail::PlyHeader header = detail::ParsePlyHeader(path, file.bytes());
        const detail::PlyElement* vertex = header.Find("vertex");
        return vertex != nullptr ? vertex->count : 0;
    }
    const double bytes_per_point = extension == ".pcd"   ? 12.0
                                   : extension == ".obj" ? 40.0
                                   : extension == ".stl" ? 17.0
                                                         : 30.0;
    return static_cast<std::uint64_t>(double(file.bytes().size()) / bytes_per_point);
}

}  // namespace pipewall
