#include "io/detail/pcd_format.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "io/detail/binary.h"
#include "io/detail/geometry_checks.h"
#include "io/detail/lzf.h"
#include "io/detail/mapped_file.h"
#include "io/detail/recentring.h"
#include "io/detail/text_parse.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"

namespace pipewall::detail {
namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
    throw IoError(path + ": " + what);
}

struct PcdField {
    std::string name;
    std::size_t size = 4;
    char type = 'F';
    std::size_t count = 1;
    std::size_t offset = 0;  ///< byte offset inside one point record
};

enum class PcdEncoding { kAscii, kBinary, kBinaryCompressed };

struct PcdHeader {
    std::vector<PcdField> fields;
    std::uint64_t width = 0;
    std::uint64_t height = 1;
    std::uint64_t points = 0;
    PcdEncoding encoding = PcdEncoding::kAscii;
    std::size_t point_size = 0;
    std::size_t body_offset = 0;
    std::size_t body_first_line = 0;
};

// Slots of the values we keep: x y z, then the normal.
constexpr int kSlotCount = 6;
constexpr std::array<std::string_view, kSlotCount> kSlotNames{"x",        "y",        "z",
                                                              "normal_x", "normal_y", "normal_z"};

// PCL's widest standard point (VFH, 308 floats) is 1232 bytes; a record of a mebibyte is no real
// point, and the bound keeps SIZE x COUNT and the record offsets far from overflowing.
constexpr std::size_t kMaxPointSize = std::size_t(1) << 20;

// The header's lines up to DATA as written, before they are checked against each other.
struct HeaderLines {
    std::vector<std::string_view> names, sizes, types, counts;
    std::optional<std::uint64_t> width, points;
    std::uint64_t height = 1;
    PcdEncoding encoding = PcdEncoding::kAscii;
    std::size_t body_offset = 0;
    std::size_t body_first_line = 0;
};

std::optional<PcdEncoding> EncodingNamed(std::string_view data) {
    if (data == "ascii") return PcdEncoding::kAscii;
    if (data == "binary") return PcdEncoding::kBinary;
    if (data == "binary_compressed") return PcdEncoding::kBinaryCompressed;
    return std::nullopt;
}

HeaderLines ReadHeaderLines(const std::string& path, std::string_view file) {
    HeaderLines header;
    LineCursor lines(file);
    std::string_view line;
    bool have_data = false;
    const auto fail_at = [&](const std::string& what) {
        Fail(path, "header line " + std::to_string(lines.line_number()) + ": " + what);
    };
    const auto unsigned_value = [&](std::string_view token, const char* key) {
        long long value = 0;
        if (!ParseInteger(token, value) || value < 0) {
            fail_at(std::string(key) + " must be a non-negative integer, got " + Quoted(token));
        }
        return static_cast<std::uint64_t>(value);
    };
    while (!have_data) {
        if (!lines.Next(line)) Fail(path, "the header has no DATA line (not a PCD file?)");
        TokenCursor tokens(line);
        std::string_view key;
        if (!tokens.Next(key) || key.front() == '#') continue;
        std::vector<std::string_view> words;
        for (std::string_view word; tokens.Next(word);) words.push_back(word);
        const auto single = [&]() {
            if (words.size() != 1) fail_at(std::string(key) + " takes one value");
            return words[0];
        };
        if (key == "VERSION" || key == "VIEWPOINT") {
            continue;  // The viewpoint is sensor metadata; PCL does not apply it to the points.
        } else if (key == "FIELDS" || key == "COLUMNS") {
            header.names = words;
        } else if (key == "SIZE") {
            header.sizes = words;
        } else if (key == "TYPE") {
            header.types = words;
        } else if (key == "COUNT") {
            header.counts = words;
        } else if (key == "WIDTH") {
            header.width = unsigned_value(single(), "WIDTH");
        } else if (key == "HEIGHT") {
            header.height = unsigned_value(single(), "HEIGHT");
        } else if (key == "POINTS") {
            header.points = unsigned_value(single(), "POINTS");
        } else if (key == "DATA") {
            const std::string_view data = single();
            const std::optional<PcdEncoding> encoding = EncodingNamed(data);
            if (!encoding) fail_at("unknown DATA encoding " + Quoted(data));
            header.encoding = *encoding;
            have_data = true;
        } else {
            fail_at("unknown header keyword " + Quoted(key));
        }
    }
    header.body_offset = lines.consumed(file);
    header.body_first_line = lines.line_number() + 1;
    return header;
}

void CheckFieldLists(const std::string& path, const HeaderLines& header) {
    const std::size_t fields = header.names.size();
    if (fields == 0) Fail(path, "the header has no FIELDS line");
    if (header.sizes.size() != fields || header.types.size() != fields ||
        (!header.counts.empty() && header.counts.size() != fields)) {
        Fail(path, "the header lists " + std::to_string(fields) + " FIELDS but " +
                       std::to_string(header.sizes.size()) + " SIZE, " +
                       std::to_string(header.types.size()) + " TYPE and " +
                       std::to_string(header.counts.size()) + " COUNT entries");
    }
}

// Field f of the header's (checked) lists, placed at `offset` in the point record.
PcdField ParseField(const std::string& path, const HeaderLines& header, std::size_t f,
                    std::size_t offset) {
    PcdField field;
    field.name = header.names[f];
    long long size = 0, count = 1;
    if (!ParseInteger(header.sizes[f], size) || size <= 0) {
        Fail(path, "field '" + field.name + "' has an invalid SIZE " + Quoted(header.sizes[f]));
    }
    if (!header.counts.empty() && (!ParseInteger(header.counts[f], count) || count <= 0)) {
        Fail(path, "field '" + field.name + "' has an invalid COUNT " + Quoted(header.counts[f]));
    }
    field.size = static_cast<std::size_t>(size);
    field.count = static_cast<std::size_t>(count);
    field.type = header.types[f].size() == 1 ? header.types[f][0] : '?';
    const bool valid_type = (field.type == 'F' && (size == 4 || size == 8)) ||
                            ((field.type == 'I' || field.type == 'U') &&
                             (size == 1 || size == 2 || size == 4 || size == 8));
    if (!valid_type) {
        Fail(path, "field '" + field.name + "' has an unsupported TYPE " + Quoted(header.types[f]) +
                       " with SIZE " + std::to_string(size));
    }
    // Division, not multiplication: SIZE x COUNT itself may overflow.
    if (field.count > (kMaxPointSize - offset) / field.size) {
        Fail(path, "field '" + field.name + "': SIZE " + std::to_string(size) + " x COUNT " +
                       std::to_string(count) + " makes a point record over " +
                       std::to_string(kMaxPointSize) + " bytes, got a bad header");
    }
    field.offset = offset;
    return field;
}

struct GridSize {
    std::uint64_t width = 0;
    std::uint64_t height = 1;
    std::uint64_t points = 0;
};

// WIDTH, HEIGHT and POINTS, the one of WIDTH and POINTS the header leaves out taken from the other.
GridSize ResolveGridSize(const std::string& path, const HeaderLines& header) {
    if (!header.width && !header.points) Fail(path, "the header has neither WIDTH nor POINTS");
    GridSize grid;
    grid.width = header.width ? *header.width : *header.points;
    grid.height = header.height;
    if (grid.height != 0 && grid.width > std::numeric_limits<std::uint64_t>::max() / grid.height) {
        Fail(path, "WIDTH x HEIGHT overflows, got " + std::to_string(grid.width) + " x " +
                       std::to_string(grid.height));
    }
    grid.points = header.points ? *header.points : grid.width * grid.height;
    if (grid.points != grid.width * grid.height) {
        Fail(path, "POINTS " + std::to_string(grid.points) + " does not equal WIDTH x HEIGHT = " +
                       std::to_string(grid.width) + " x " + std::to_string(grid.height));
    }
    return grid;
}

PcdHeader ParseHeader(const std::string& path, std::string_view file) {
    const HeaderLines lines = ReadHeaderLines(path, file);
    CheckFieldLists(path, lines);
    PcdHeader header;
    for (std::size_t f = 0; f < lines.names.size(); ++f) {
        PcdField field = ParseField(path, lines, f, header.point_size);
        header.point_size += field.size * field.count;
        header.fields.push_back(std::move(field));
    }
    const GridSize grid = ResolveGridSize(path, lines);
    header.width = grid.width;
    header.height = grid.height;
    header.points = grid.points;
    header.encoding = lines.encoding;
    header.body_offset = lines.body_offset;
    header.body_first_line = lines.body_first_line;
    return header;
}

double LoadValue(const char* p, const PcdField& field) {
    switch (field.type) {
        case 'F':
            return field.size == 4 ? Load<float>(p, false) : Load<double>(p, false);
        case 'I':
            switch (field.size) {
                case 1:
                    return Load<std::int8_t>(p, false);
                case 2:
                    return Load<std::int16_t>(p, false);
                case 4:
                    return Load<std::int32_t>(p, false);
                default:
                    return static_cast<double>(Load<std::int64_t>(p, false));
            }
        default:
            switch (field.size) {
                case 1:
                    return Load<std::uint8_t>(p, false);
                case 2:
                    return Load<std::uint16_t>(p, false);
                case 4:
                    return Load<std::uint32_t>(p, false);
                default:
                    return static_cast<double>(Load<std::uint64_t>(p, false));
            }
    }
}

class Reader {
   public:
    /// keep_missing: an organized cloud's NaN points stay in their place in the grid.
    Reader(const std::string& path, const PcdHeader& header, std::string_view file, bool recentre,
           bool keep_missing)
        : path_(path), header_(header), file_(file), keep_missing_(keep_missing),
          recentring_(recentre) {
        for (std::size_t f = 0; f < header.fields.size(); ++f) {
            for (int s = 0; s < kSlotCount; ++s) {
                if (header.fields[f].name != kSlotNames[s]) continue;
                if (field_of_slot_[s] >= 0) {
                    Fail(path, "field '" + header.fields[f].name + "' appears twice");
                }
                if (header.fields[f].count != 1) {
                    Fail(path, "field '" + header.fields[f].name + "' has COUNT " +
                                   std::to_string(header.fields[f].count) + ", expected 1");
                }
                field_of_slot_[s] = static_cast<int>(f);
            }
        }
        for (int s = 0; s < 3; ++s) {
            if (field_of_slot_[s] < 0) {
                Fail(path, "no '" + std::string(kSlotNames[s]) + "' field in FIELDS");
            }
        }
        has_normals_ = field_of_slot_[3] >= 0 && field_of_slot_[4] >= 0 && field_of_slot_[5] >= 0;
        slots_ = has_normals_ ? kSlotCount : 3;
    }

    PointCloud Read() {
        switch (header_.encoding) {
            case PcdEncoding::kAscii:
                ReadAscii();
                break;
            case PcdEncoding::kBinary:
                ReadBinary();
                break;
            case PcdEncoding::kBinaryCompressed:
                ReadCompressed();
                break;
        }
        return std::move(cloud_);
    }

    const Eigen::Vector3d& origin() const { return recentring_.origin(); }

   private:
    void Reserve(std::uint64_t bound) {
        const auto count = static_cast<std::size_t>(std::min(header_.points, bound));
        cloud_.points.reserve(count);
        if (has_normals_) cloud_.normals.reserve(count);
    }

    void Store(std::uint64_t index, const std::array<double, kSlotCount>& values) {
        const Eigen::Vector3f point = recentring_.Apply(values[0], values[1], values[2]);
        if (!point.allFinite()) {
            // Organized clouds keep their grid by writing NaN where the sensor saw nothing.
            const bool missing = header_.height > 1 && point.array().isNaN().any();
            if (!missing) throw NonFiniteError(path_, "point", static_cast<std::size_t>(index), point);
            if (!keep_missing_) return;
        }
        cloud_.points.push_back(point);
        if (has_normals_) {
            cloud_.normals.emplace_back(static_cast<float>(values[3]),
                                        static_cast<float>(values[4]),
                                        static_cast<float>(values[5]));
        }
    }

    void CheckNothingAfter(const char* cursor) const {
        const char* end = file_.data() + file_.size();
        const std::string_view rest(cursor, static_cast<std::size_t>(end - cursor));
        // Tolerate a trailing newline; more means POINTS does not match the data.
        if (!rest.empty() && !(rest.size() <= 2 && IsBlank(rest))) {
            Fail(path_, std::to_string(rest.size()) +
                            " bytes of data after the last point: POINTS does not match the data");
        }
    }

    void ReadAscii() {
        const std::string_view body = file_.substr(header_.body_offset);
        LineCursor lines(body, header_.body_first_line);
        Reserve(body.size() / 2);
        std::string_view line, token;
        std::array<double, kSlotCount> values{};
        for (std::uint64_t i = 0; i < header_.points; ++i) {
            if (!lines.NextNonBlank(line)) {
                Fail(path_, "truncated ascii point data: expected " +
                                std::to_string(header_.points) + " points, file ends after " +
                                std::to_string(i));
            }
            const auto where = [&] {
                return "line " + std::to_string(lines.line_number()) + ": point " +
                       std::to_string(i);
            };
            TokenCursor tokens(line);
            for (std::size_t f = 0; f < header_.fields.size(); ++f) {
                for (std::size_t k = 0; k < header_.fields[f].count; ++k) {
                    if (!tokens.Next(token)) Fail(path_, where() + " has fewer values than FIELDS");
                    double value = 0.0;
                    if (!ParseDouble(token, value)) {
                        Fail(path_, where() + ": malformed number " + Quoted(token));
                    }
                    for (int s = 0; s < slots_; ++s) {
                        if (field_of_slot_[s] == static_cast<int>(f)) values[s] = value;
                    }
                }
            }
            if (!tokens.AtEnd()) Fail(path_, where() + " has more values than FIELDS");
            Store(i, values);
        }
        if (lines.NextNonBlank(line)) {
            Fail(path_, "line " + std::to_string(lines.line_number()) +
                            ": data after the last point: POINTS does not match the data");
        }
    }

    void ReadBinary() {
        const char* cursor = file_.data() + header_.body_offset;
        const auto available = static_cast<std::uint64_t>(file_.size() - header_.body_offset);
        const std::size_t stride = header_.point_size;
        if (header_.points > available / stride) {
            Fail(path_, "truncated binary point data: expected " + std::to_string(header_.points) +
                            " points, file ends after " + std::to_string(available / stride));
        }
        Reserve(header_.points);
        std::array<double, kSlotCount> values{};
        for (std::uint64_t i = 0; i < header_.points; ++i) {
            const char* record = cursor + i * stride;
            for (int s = 0; s < slots_; ++s) {
                const PcdField& field = header_.fields[field_of_slot_[s]];
                values[s] = LoadValue(record + field.offset, field);
            }
            Store(i, values);
        }
        CheckNothingAfter(cursor + header_.points * stride);
    }

    void ReadCompressed() {
        const char* cursor = file_.data() + header_.body_offset;
        const std::size_t available = file_.size() - header_.body_offset;
        if (available < 8) {
            Fail(path_, "truncated binary_compressed data: the 8-byte size block is missing");
        }
        const auto compressed = Load<std::uint32_t>(cursor, false);
        const auto uncompressed = Load<std::uint32_t>(cursor + 4, false);
        if (header_.points > std::numeric_limits<std::uint32_t>::max() / header_.point_size) {
            Fail(path_, "binary_compressed data holds at most 4 GiB, got " +
                            std::to_string(header_.points) + " points of " +
                            std::to_string(header_.point_size) + " bytes");
        }
        const std::uint64_t expected = header_.points * header_.point_size;
        if (uncompressed != expected) {
            Fail(path_, "binary_compressed data unpacks to " + std::to_string(uncompressed) +
                            " bytes, but " + std::to_string(header_.points) + " points of " +
                            std::to_string(header_.point_size) + " bytes need " +
                            std::to_string(expected));
        }
        if (compressed > available - 8) {
            Fail(path_, "truncated binary_compressed data: expected " + std::to_string(compressed) +
                            " compressed bytes, file has " + std::to_string(available - 8));
        }
        // LZF expands a 3-byte back reference to at most 264 bytes; a larger claim is corrupt and
        // must not make us allocate.
        constexpr std::uint64_t kMaxRatio = 88;
        if (expected > static_cast<std::uint64_t>(compressed) * kMaxRatio + 64) {
            Fail(path_, "corrupt binary_compressed data: " + std::to_string(compressed) +
                            " bytes cannot unpack to " + std::to_string(expected));
        }
        std::vector<unsigned char> unpacked(static_cast<std::size_t>(expected));
        const auto* packed = reinterpret_cast<const unsigned char*>(cursor + 8);
        if (expected > 0 &&
            LzfDecompress(packed, compressed, unpacked.data(), unpacked.size()) != expected) {
            Fail(path_, "corrupt binary_compressed data: LZF decompression failed");
        }
        // No CheckNothingAfter here: the block sizes already pin down the data, and files written
        // by older PCL versions carry unused bytes after the compressed block.

        // PCL stores compressed clouds field by field: all x, then all y, and so on.
        std::array<const unsigned char*, kSlotCount> columns{};
        for (int s = 0; s < slots_; ++s) {
            const PcdField& field = header_.fields[field_of_slot_[s]];
            columns[s] = unpacked.data() + header_.points * field.offset;
        }
        Reserve(header_.points);
        std::array<double, kSlotCount> values{};
        for (std::uint64_t i = 0; i < header_.points; ++i) {
            for (int s = 0; s < slots_; ++s) {
                const PcdField& field = header_.fields[field_of_slot_[s]];
                values[s] =
                    LoadValue(reinterpret_cast<const char*>(columns[s] + i * field.size), field);
            }
            Store(i, values);
        }
    }

    const std::string& path_;
    const PcdHeader& header_;
    std::string_view file_;
    std::array<int, kSlotCount> field_of_slot_{-1, -1, -1, -1, -1, -1};
    bool keep_missing_ = false;
    bool has_normals_ = false;
    int slots_ = 3;
    PointRecentring recentring_;
    PointCloud cloud_;
};

}  // namespace

PointCloud ReadPcd(const std::string& path, Eigen::Vector3d* origin) {
    const MappedFile file(path);
    const PcdHeader header = ParseHeader(path, file.bytes());
    Reader reader(path, header, file.bytes(), origin != nullptr, false);
    PointCloud cloud = reader.Read();
    if (origin != nullptr) *origin = reader.origin();
    NormalizeNormals(path, cloud.normals);
    return cloud;
}

OrganizedPointCloud ReadOrganizedPcd(const std::string& path) {
    const MappedFile file(path);
    const PcdHeader header = ParseHeader(path, file.bytes());
    Reader reader(path, header, file.bytes(), false, true);
    OrganizedPointCloud organized;
    organized.points = reader.Read().points;
    organized.width = static_cast<std::size_t>(header.width);
    organized.height = static_cast<std::size_t>(header.height);
    return organized;
}

void WritePcd(const std::string& path, const PointCloud& cloud) {
    const bool with_normals = cloud.has_normals();
    const std::string n = std::to_string(cloud.size());
    std::string header = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n";
    if (with_normals) {
        header +=
            "FIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\n"
            "COUNT 1 1 1 1 1 1\n";
    } else {
        header += "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
    }
    header += "WIDTH " + n + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n";
    WriteFileAtomically(path, [&](const std::string& temporary) {
        FileWriter out(temporary, path);
        out.Write(header);
        WritePointRecords(out, cloud.points,
                          with_normals ? cloud.normals : std::vector<Eigen::Vector3f>{});
        out.Close();
    });
}

}  // namespace pipewall::detail
