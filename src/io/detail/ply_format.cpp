#include "io/detail/ply_format.h"

#include <array>
#include <climits>
#include <limits>

#include "io/detail/binary.h"
#include "io/detail/geometry_checks.h"
#include "io/detail/mapped_file.h"
#include "io/detail/recentring.h"
#include "io/detail/text_parse.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"

namespace pipewall::detail {
namespace {

constexpr std::size_t SizeOf(PlyScalar type) {
    switch (type) {
        case PlyScalar::kInt8:
        case PlyScalar::kUint8:
            return 1;
        case PlyScalar::kInt16:
        case PlyScalar::kUint16:
            return 2;
        case PlyScalar::kInt32:
        case PlyScalar::kUint32:
        case PlyScalar::kFloat32:
            return 4;
        case PlyScalar::kFloat64:
            return 8;
    }
    return 0;
}

bool IsInteger(PlyScalar type) {
    return type != PlyScalar::kFloat32 && type != PlyScalar::kFloat64;
}

bool ParseScalarName(std::string_view name, PlyScalar& type) {
    struct Entry {
        std::string_view name;
        PlyScalar type;
    };
    static constexpr std::array<Entry, 16> kNames{{
        {"char", PlyScalar::kInt8},
        {"int8", PlyScalar::kInt8},
        {"uchar", PlyScalar::kUint8},
        {"uint8", PlyScalar::kUint8},
        {"short", PlyScalar::kInt16},
        {"int16", PlyScalar::kInt16},
        {"ushort", PlyScalar::kUint16},
        {"uint16", PlyScalar::kUint16},
        {"int", PlyScalar::kInt32},
        {"int32", PlyScalar::kInt32},
        {"uint", PlyScalar::kUint32},
        {"uint32", PlyScalar::kUint32},
        {"float", PlyScalar::kFloat32},
        {"float32", PlyScalar::kFloat32},
        {"double", PlyScalar::kFloat64},
        {"float64", PlyScalar::kFloat64},
    }};
    for (const Entry& entry : kNames) {
        if (entry.name == name) {
            type = entry.type;
            return true;
        }
    }
    return false;
}

double LoadScalar(const char* p, PlyScalar type, bool swap) {
    switch (type) {
        case PlyScalar::kInt8:
            return Load<std::int8_t>(p, swap);
        case PlyScalar::kUint8:
            return Load<std::uint8_t>(p, swap);
        case PlyScalar::kInt16:
            return Load<std::int16_t>(p, swap);
        case PlyScalar::kUint16:
            return Load<std::uint16_t>(p, swap);
        case PlyScalar::kInt32:
            return Load<std::int32_t>(p, swap);
        case PlyScalar::kUint32:
            return Load<std::uint32_t>(p, swap);
        case PlyScalar::kFloat32:
            return Load<float>(p, swap);
        case PlyScalar::kFloat64:
            return Load<double>(p, swap);
    }
    return 0.0;
}

// Only called for integer types (the header parser rejects float list counts and indices).
long long LoadInteger(const char* p, PlyScalar type, bool swap) {
    switch (type) {
        case PlyScalar::kInt8:
            return Load<std::int8_t>(p, swap);
        case PlyScalar::kUint8:
            return Load<std::uint8_t>(p, swap);
        case PlyScalar::kInt16:
            return Load<std::int16_t>(p, swap);
        case PlyScalar::kUint16:
            return Load<std::uint16_t>(p, swap);
        case PlyScalar::kInt32:
            return Load<std::int32_t>(p, swap);
        case PlyScalar::kUint32:
            return Load<std::uint32_t>(p, swap);
        default:
            return 0;
    }
}

std::string Plural(const std::string& element) {
    if (element == "vertex") return "vertices";
    if (element == "face") return "faces";
    return element + " elements";
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
    throw IoError(path + ": " + what);
}

// Where each vertex property goes: slots 0-2 are x y z, 3-5 the normal, -1 ignored.
constexpr int kIgnored = -1;
constexpr int kSlotCount = 6;

struct VertexLayout {
    std::vector<int> slot_of_property;
    bool has_normals = false;
};

VertexLayout LayoutVertices(const std::string& path, const PlyElement& element) {
    static constexpr std::array<std::string_view, kSlotCount> kNames{"x",  "y",  "z",
                                                                     "nx", "ny", "nz"};
    static constexpr std::array<std::string_view, 3> kAlternativeNormals{"normal_x", "normal_y",
                                                                         "normal_z"};
    VertexLayout layout;
    std::array<bool, kSlotCount> found{};
    for (const PlyProperty& property : element.properties) {
        int slot = kIgnored;
        for (int s = 0; s < kSlotCount; ++s) {
            if (property.name == kNames[s] ||
                (s >= 3 && property.name == kAlternativeNormals[s - 3])) {
                slot = s;
            }
        }
        if (slot != kIgnored && (found[slot] || property.is_list)) {
            if (property.is_list) Fail(path, "vertex property '" + property.name + "' is a list");
            Fail(path, "vertex element has two properties for '" + std::string(kNames[slot]) + "'");
        }
        if (slot != kIgnored) found[slot] = true;
        layout.slot_of_property.push_back(slot);
    }
    for (int s = 0; s < 3; ++s) {
        if (!found[s])
            Fail(path, "vertex element has no '" + std::string(kNames[s]) + "' property");
    }
    layout.has_normals = found[3] && found[4] && found[5];
    if (!layout.has_normals) {
        for (int& slot : layout.slot_of_property) {
            if (slot >= 3) slot = kIgnored;
        }
    }
    return layout;
}

std::size_t FindFaceIndexList(const std::string& path, const PlyElement& element) {
    for (std::size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.name == "vertex_indices" || property.name == "vertex_index") {
            if (!property.is_list)
                Fail(path, "face property '" + property.name + "' is not a list");
            if (!IsInteger(property.type)) {
                Fail(path, "face property '" + property.name + "' does not hold integers");
            }
            return p;
        }
    }
    Fail(path, "face element has no 'vertex_indices' list");
}

enum class Role { kVertices, kFaces, kSkip };

// Walks the body of one file, element by element.
class BodyReader {
   public:
    BodyReader(const std::string& path, const PlyHeader& header, std::string_view file,
               bool read_faces, bool recentre)
        : path_(path), header_(header), file_(file), read_faces_(read_faces), recentring_(recentre) {}

    PlyGeometry Read() {
        const PlyElement* vertex = header_.Find("vertex");
        if (vertex == nullptr) Fail(path_, "no vertex element in the header");
        vertex_count_ = vertex->count;
        // Check the layouts before any data, so header mistakes are reported as such.
        layout_ = LayoutVertices(path_, *vertex);
        const PlyElement* face = header_.Find("face");
        if (read_faces_ && face != nullptr) face_list_ = FindFaceIndexList(path_, *face);
        if (header_.encoding == PlyEncoding::kAscii) {
            ReadAscii();
        } else {
            ReadBinary(header_.encoding == PlyEncoding::kBinaryBigEndian);
        }
        geometry_.origin = recentring_.origin();
        return std::move(geometry_);
    }

   private:
    Role RoleOf(const PlyElement& element) const {
        if (&element == header_.Find("vertex")) return Role::kVertices;
        if (read_faces_ && &element == header_.Find("face")) return Role::kFaces;
        return Role::kSkip;
    }

    void Prepare(const PlyElement& element, Role role, std::uint64_t reservable) {
        if (role == Role::kVertices) {
            // Reserve no more than the data could hold, so a lying header cannot make us
            // allocate gigabytes.
            const std::size_t count = static_cast<std::size_t>(std::min(element.count, reservable));
            geometry_.vertices.reserve(count);
            if (layout_.has_normals) geometry_.normals.reserve(count);
        } else if (role == Role::kFaces) {
            geometry_.triangles.reserve(
                static_cast<std::size_t>(std::min(element.count, reservable)));
        }
    }

    void StoreVertex(const std::array<double, kSlotCount>& values) {
        geometry_.vertices.push_back(recentring_.Apply(values[0], values[1], values[2]));
        if (layout_.has_normals) {
            geometry_.normals.emplace_back(static_cast<float>(values[3]),
                                           static_cast<float>(values[4]),
                                           static_cast<float>(values[5]));
        }
    }

    void StoreFace(std::uint64_t face, std::size_t count) {
        if (count < 3) {
            Fail(path_, "face " + std::to_string(face) + " has " + std::to_string(count) +
                            " vertex indices, a polygon needs at least 3");
        }
        AppendFan(polygon_.data(), count, geometry_.triangles);
    }

    int CheckedIndex(std::uint64_t face, long long index) const {
        if (index < 0 || static_cast<unsigned long long>(index) >= vertex_count_ ||
            index > INT_MAX) {
            Fail(path_, "face " + std::to_string(face) + " indexes vertex " +
                            std::to_string(index) + ", but the file has " +
                            std::to_string(vertex_count_) + " vertices");
        }
        return static_cast<int>(index);
    }

    [[noreturn]] void FailTruncated(const char* encoding, const PlyElement& element,
                                    std::uint64_t complete) const {
        Fail(path_, std::string("truncated ") + encoding + " " + element.name + " data: expected " +
                        std::to_string(element.count) + " " + Plural(element.name) +
                        ", file ends after " + std::to_string(complete));
    }

    void ReadBinary(bool swap) {
        const char* cursor = file_.data() + header_.body_offset;
        const char* const end = file_.data() + file_.size();
        for (const PlyElement& element : header_.elements) {
            const Role role = RoleOf(element);
            bool fixed = true;
            std::size_t stride = 0;
            for (const PlyProperty& property : element.properties) {
                fixed = fixed && !property.is_list;
                stride += property.is_list ? SizeOf(property.count_type) : SizeOf(property.type);
            }
            const auto available = static_cast<std::uint64_t>(end - cursor);
            Prepare(element, role, stride == 0 ? 0 : available / stride);
            if (fixed) {
                if (stride > 0 && element.count > available / stride) {
                    FailTruncated("binary", element, available / stride);
                }
                if (role == Role::kVertices) ReadFixedVertices(element, cursor, stride, swap);
                cursor += element.count * stride;
            } else {
                for (std::uint64_t i = 0; i < element.count; ++i) {
                    ReadVariableRecord(element, role, i, cursor, end, swap);
                }
            }
        }
        const std::string_view rest(cursor, static_cast<std::size_t>(end - cursor));
        // Tolerate the newline some writers append; more means the header's counts are wrong.
        if (!rest.empty() && !(rest.size() <= 2 && IsBlank(rest))) {
            Fail(path_, std::to_string(rest.size()) +
                            " bytes of data after the last element: the header's element "
                            "counts do not match the data");
        }
    }

    void ReadFixedVertices(const PlyElement& element, const char* data, std::size_t stride,
                           bool swap) {
        std::array<std::size_t, kSlotCount> offsets{};
        std::array<PlyScalar, kSlotCount> types{};
        std::size_t offset = 0;
        for (std::size_t p = 0; p < element.properties.size(); ++p) {
            const int slot = layout_.slot_of_property[p];
            if (slot != kIgnored) {
                offsets[slot] = offset;
                types[slot] = element.properties[p].type;
            }
            offset += SizeOf(element.properties[p].type);
        }
        const int slots = layout_.has_normals ? kSlotCount : 3;
        bool native_floats = !swap;
        for (int s = 0; s < slots; ++s)
            native_floats = native_floats && types[s] == PlyScalar::kFloat32;
        if (native_floats) {
            // The common case (our own writer, most scanners): plain copies, no conversions.
            const auto count = static_cast<std::size_t>(element.count);
            geometry_.vertices.resize(count);
            if (layout_.has_normals) geometry_.normals.resize(count);
            for (std::size_t i = 0; i < count; ++i) {
                const char* record = data + i * stride;
                float* point = geometry_.vertices[i].data();
                for (int a = 0; a < 3; ++a)
                    std::memcpy(point + a, record + offsets[a], sizeof(float));
                if (!layout_.has_normals) continue;
                float* normal = geometry_.normals[i].data();
                for (int a = 0; a < 3; ++a) {
                    std::memcpy(normal + a, record + offsets[3 + a], sizeof(float));
                }
            }
            recentring_.ApplyInPlace(geometry_.vertices);
            return;
        }
        std::array<double, kSlotCount> values{};
        for (std::uint64_t i = 0; i < element.count; ++i) {
            const char* record = data + i * stride;
            for (int s = 0; s < slots; ++s) {
                values[s] = LoadScalar(record + offsets[s], types[s], swap);
            }
            StoreVertex(values);
        }
    }

    void ReadVariableRecord(const PlyElement& element, Role role, std::uint64_t i,
                            const char*& cursor, const char* end, bool swap) {
        std::array<double, kSlotCount> values{};
        for (std::size_t p = 0; p < element.properties.size(); ++p) {
            const PlyProperty& property = element.properties[p];
            if (!property.is_list) {
                const std::size_t size = SizeOf(property.type);
                if (static_cast<std::size_t>(end - cursor) < size)
                    FailTruncated("binary", element, i);
                if (role == Role::kVertices && layout_.slot_of_property[p] != kIgnored) {
                    values[layout_.slot_of_property[p]] = LoadScalar(cursor, property.type, swap);
                }
                cursor += size;
                continue;
            }
            const std::size_t count_size = SizeOf(property.count_type);
            if (static_cast<std::size_t>(end - cursor) < count_size)
                FailTruncated("binary", element, i);
            const long long count = LoadInteger(cursor, property.count_type, swap);
            cursor += count_size;
            if (count < 0) {
                Fail(path_, element.name + " " + std::to_string(i) +
                                " has a list of negative length " + std::to_string(count));
            }
            const std::size_t size = SizeOf(property.type);
            if (static_cast<std::uint64_t>(end - cursor) / size <
                static_cast<std::uint64_t>(count)) {
                FailTruncated("binary", element, i);
            }
            if (role == Role::kFaces && p == face_list_) {
                polygon_.resize(static_cast<std::size_t>(count));
                for (long long k = 0; k < count; ++k) {
                    polygon_[k] =
                        CheckedIndex(i, LoadInteger(cursor + k * size, property.type, swap));
                }
                StoreFace(i, static_cast<std::size_t>(count));
            }
            cursor += static_cast<std::size_t>(count) * size;
        }
        if (role == Role::kVertices) StoreVertex(values);
    }

    void ReadAscii() {
        const std::string_view body = file_.substr(header_.body_offset);
        LineCursor lines(body, header_.body_first_line);
        for (const PlyElement& element : header_.elements) {
            const Role role = RoleOf(element);
            // An ascii record takes at least two bytes ("0\n").
            Prepare(element, role, body.size() / 2);
            std::string_view line;
            for (std::uint64_t i = 0; i < element.count; ++i) {
                if (!lines.NextNonBlank(line)) FailTruncated("ascii", element, i);
                ReadAsciiRecord(element, role, i, line, lines.line_number());
            }
        }
        std::string_view line;
        if (lines.NextNonBlank(line)) {
            Fail(path_, "line " + std::to_string(lines.line_number()) +
                            ": data after the last element: the header's element counts do not "
                            "match the data");
        }
    }

    void ReadAsciiRecord(const PlyElement& element, Role role, std::uint64_t i,
                         std::string_view line, std::size_t line_number) {
        const auto where = [&] {
            return "line " + std::to_string(line_number) + ": " + element.name + " " +
                   std::to_string(i);
        };
        TokenCursor tokens(line);
        std::string_view token;
        const auto next_number = [&](double& value) {
            if (!tokens.Next(token)) Fail(path_, where() + " has fewer values than its properties");
            if (!ParseDouble(token, value))
                Fail(path_, where() + ": malformed number " + Quoted(token));
        };
        const auto next_integer = [&](long long& value) {
            if (!tokens.Next(token)) Fail(path_, where() + " has fewer values than its properties");
            if (!ParseInteger(token, value))
                Fail(path_, where() + ": malformed integer " + Quoted(token));
        };
        std::array<double, kSlotCount> values{};
        for (std::size_t p = 0; p < element.properties.size(); ++p) {
            const PlyProperty& property = element.properties[p];
            if (!property.is_list) {
                double value = 0.0;
                next_number(value);
                if (role == Role::kVertices && layout_.slot_of_property[p] != kIgnored) {
                    values[layout_.slot_of_property[p]] = value;
                }
                continue;
            }
            long long count = 0;
            next_integer(count);
            if (count < 0) {
                Fail(path_, where() + " has a list of negative length " + std::to_string(count));
            }
            const bool indices = role == Role::kFaces && p == face_list_;
            if (indices) polygon_.clear();
            for (long long k = 0; k < count; ++k) {
                if (indices) {
                    long long index = 0;
                    next_integer(index);
                    polygon_.push_back(CheckedIndex(i, index));
                } else {
                    double ignored = 0.0;
                    next_number(ignored);
                }
            }
            if (indices) StoreFace(i, polygon_.size());
        }
        if (!tokens.AtEnd()) Fail(path_, where() + " has more values than its properties");
        if (role == Role::kVertices) StoreVertex(values);
    }

    const std::string& path_;
    const PlyHeader& header_;
    std::string_view file_;
    bool read_faces_;
    PointRecentring recentring_;
    std::uint64_t vertex_count_ = 0;
    VertexLayout layout_;
    std::size_t face_list_ = 0;
    std::vector<int> polygon_;
    PlyGeometry geometry_;
};

}  // namespace

const PlyElement* PlyHeader::Find(std::string_view name) const {
    for (const PlyElement& element : elements) {
        if (element.name == name) return &element;
    }
    return nullptr;
}

PlyHeader ParsePlyHeader(const std::string& path, std::string_view file) {
    LineCursor lines(file);
    std::string_view line;
    if (!lines.Next(line) || line != "ply")
        Fail(path, "not a PLY file: the first line is not 'ply'");
    PlyHeader header;
    bool have_format = false;
    const auto fail_at = [&](const std::string& what) {
        Fail(path, "header line " + std::to_string(lines.line_number()) + ": " + what);
    };
    const auto scalar = [&](std::string_view name) {
        PlyScalar type{};
        if (!ParseScalarName(name, type)) fail_at("unknown property type " + Quoted(name));
        return type;
    };
    while (true) {
        if (!lines.Next(line)) Fail(path, "the header has no end_header line");
        TokenCursor tokens(line);
        std::string_view keyword;
        if (!tokens.Next(keyword)) continue;
        if (keyword == "end_header") break;
        if (keyword == "comment" || keyword == "obj_info") continue;
        std::vector<std::string_view> words;
        for (std::string_view word; tokens.Next(word);) words.push_back(word);
        if (keyword == "format") {
            if (have_format || !header.elements.empty()) fail_at("misplaced format line");
            if (words.size() != 2 || words[1] != "1.0") fail_at("expected 'format <encoding> 1.0'");
            if (words[0] == "ascii") {
                header.encoding = PlyEncoding::kAscii;
            } else if (words[0] == "binary_little_endian") {
                header.encoding = PlyEncoding::kBinaryLittleEndian;
            } else if (words[0] == "binary_big_endian") {
                header.encoding = PlyEncoding::kBinaryBigEndian;
            } else {
                fail_at("unknown format " + Quoted(words[0]));
            }
            have_format = true;
        } else if (keyword == "element") {
            if (!have_format) fail_at("element before the format line");
            long long count = 0;
            if (words.size() != 2 || !ParseInteger(words[1], count) || count < 0) {
                fail_at("expected 'element <name> <count>'");
            }
            header.elements.push_back(
                {std::string(words[0]), static_cast<std::uint64_t>(count), {}});
        } else if (keyword == "property") {
            if (header.elements.empty()) fail_at("property before any element");
            PlyProperty property;
            if (!words.empty() && words[0] == "list") {
                if (words.size() != 4)
                    fail_at("expected 'property list <count type> <type> <name>'");
                property.is_list = true;
                property.count_type = scalar(words[1]);
                property.type = scalar(words[2]);
                if (!IsInteger(property.count_type))
                    fail_at("list count type must be an integer type");
                property.name = words[3];
            } else {
                if (words.size() != 2) fail_at("expected 'property <type> <name>'");
                property.type = scalar(words[0]);
                property.name = words[1];
            }
            header.elements.back().properties.push_back(std::move(property));
        } else {
            fail_at("unknown keyword " + Quoted(keyword));
        }
    }
    if (!have_format) Fail(path, "the header has no format line");
    header.body_offset = lines.consumed(file);
    header.body_first_line = lines.line_number() + 1;
    return header;
}

PlyGeometry ReadPly(const std::string& path, bool read_faces, bool recentre) {
    const MappedFile file(path);
    const PlyHeader header = ParsePlyHeader(path, file.bytes());
    return BodyReader(path, header, file.bytes(), read_faces, recentre).Read();
}

void WritePly(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals,
              const std::vector<Eigen::Vector3i>* triangles) {
    const bool with_normals = !normals.empty();
    std::string header = "ply\nformat binary_little_endian 1.0\ncomment written by pipewall\n";
    header += "element vertex " + std::to_string(vertices.size()) + "\n";
    header += "property float x\nproperty float y\nproperty float z\n";
    if (with_normals) header += "property float nx\nproperty float ny\nproperty float nz\n";
    if (triangles != nullptr) {
        header += "element face " + std::to_string(triangles->size()) + "\n";
        header += "property list uchar int vertex_indices\n";
    }
    header += "end_header\n";

    WriteFileAtomically(path, [&](const std::string& temporary) {
        FileWriter out(temporary, path);
        out.Write(header);
        WritePointRecords(out, vertices, normals);
        if (triangles != nullptr) {
            constexpr std::size_t kChunk = 1 << 16;
            constexpr std::size_t kRecord = 1 + 3 * sizeof(std::int32_t);
            std::vector<char> bytes;
            for (std::size_t begin = 0; begin < triangles->size(); begin += kChunk) {
                const std::size_t end = std::min(triangles->size(), begin + kChunk);
                bytes.resize((end - begin) * kRecord);
                char* p = bytes.data();
                for (std::size_t t = begin; t < end; ++t, p += kRecord) {
                    p[0] = 3;
                    std::memcpy(p + 1, (*triangles)[t].data(), 3 * sizeof(std::int32_t));
                }
                out.Write(bytes.data(), bytes.size());
            }
        }
        out.Close();
    });
}

void WritePlyDoubles(const std::string& path, const std::vector<Eigen::Vector3f>& points,
                     const Eigen::Vector3d& origin) {
    std::string header = "ply\nformat binary_little_endian 1.0\ncomment written by pipewall\n";
    header += "element vertex " + std::to_string(points.size()) + "\n";
    header += "property double x\nproperty double y\nproperty double z\nend_header\n";
    WriteFileAtomically(path, [&](const std::string& temporary) {
        FileWriter out(temporary, path);
        out.Write(header);
        constexpr std::size_t kChunk = 1 << 16;
        std::vector<double> values;
        for (std::size_t begin = 0; begin < points.size(); begin += kChunk) {
            const std::size_t end = std::min(points.size(), begin + kChunk);
            values.clear();
            for (std::size_t i = begin; i < end; ++i) {
                for (int a = 0; a < 3; ++a) values.push_back(origin[a] + double(points[i][a]));
            }
            out.Write(values.data(), values.size() * sizeof(double));
        }
        out.Close();
    });
}

}  // namespace pipewall::detail
