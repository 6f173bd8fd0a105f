#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "pipewall/batch/batch.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

std::string ReadWhole(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path + ": cannot open the manifest");
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

// RFC 4180 records: fields separated by commas, quoted fields may hold commas, newlines and
// doubled quotes.
std::vector<std::vector<std::string>> CsvRecords(const std::string& path, const std::string& text) {
    std::vector<std::vector<std::string>> records;
    std::vector<std::string> record;
    std::string field;
    bool quoted = false, field_started = false;
    for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (quoted) {
            if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
                field += '"';
                ++i;
            } else if (c == '"') {
                quoted = false;
            } else {
                field += c;
            }
            continue;
        }
        if (c == '"' && !field_started) {
            quoted = field_started = true;
        } else if (c == ',') {
            record.push_back(field);
            field.clear();
            field_started = false;
        } else if (c == '\n' || c == '\r') {
            if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
            record.push_back(field);
            field.clear();
            field_started = false;
            const bool blank = record.size() == 1 && record[0].empty();
            if (!blank) records.push_back(record);
            record.clear();
        } else {
            field += c;
            field_started = true;
        }
    }
    if (quoted) throw ConfigError(path + ": a quoted field is not closed");
    if (field_started || !record.empty()) {
        record.push_back(field);
        records.push_back(record);
    }
    return records;
}

std::string Trim(const std::string& s) {
    const auto begin = s.find_first_not_of(" \t");
    if (begin == std::string::npos) return "";
    return s.substr(begin, s.find_last_not_of(" \t") - begin + 1);
}

std::vector<std::string> SplitOverrides(const std::string& text) {
    std::vector<std::string> out;
    std::stringstream stream(text);
    for (std::string part; std::getline(stream, part, ';');) {
        part = Trim(part);
        if (!part.empty()) out.push_back(part);
    }
    return out;
}

// Relative to the manifest's folder, so a manifest travels with its scans.
std::string Resolve(const fs::path& base, const std::string& file) {
    if (file.empty()) return file;
    const fs::path p(file);
    return (p.is_absolute() ? p : base / p).lexically_normal().string();
}

void CheckScan(const std::string& where, const BatchScan& scan, std::set<std::string>& ids) {
    if (scan.id.empty()) throw ConfigError(where + ": id: must not be empty");
    for (char c : scan.id) {
        const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
        if (!ok || scan.id == "." || scan.id == "..") {
            throw ConfigError(where + ": id: letters, digits, '.', '_' and '-' only (it names a "
                              "folder), got \"" + scan.id + "\"");
        }
    }
    if (!ids.insert(scan.id).second) {
        throw ConfigError(where + ": id: \"" + scan.id + "\" appears twice in the manifest");
    }
    if (scan.inputs.empty() || scan.inputs.size() > 2) {
        throw ConfigError(where + ": needs one scan, or the bore and the outside, got " +
                          std::to_string(scan.inputs.size()) + " inputs");
    }
}

BatchManifest ReadCsv(const std::string& path, const std::string& text) {
    const auto records = CsvRecords(path, text);
    if (records.empty()) throw ConfigError(path + ": the manifest is empty");
    const std::vector<std::string>& header = records.front();
    std::vector<int> column(5, -1);
    const char* names[] = {"id", "scan", "outside", "truth", "set"};
    for (std::size_t c = 0; c < header.size(); ++c) {
        const std::string name = Trim(header[c]);
        bool known = false;
        for (int k = 0; k < 5; ++k) {
            if (name == names[k]) {
                column[k] = int(c);
                known = true;
            }
        }
        if (!known) {
            throw ConfigError(path + ": header: unknown column \"" + name +
                              "\" (expected id, scan, outside, truth, set)");
        }
    }
    if (column[0] < 0 || column[1] < 0) {
        throw ConfigError(path + ": header: the columns id and scan are required");
    }
    BatchManifest manifest;
    manifest.path = path;
    const fs::path base = fs::absolute(path).parent_path();
    std::set<std::string> ids;
    for (std::size_t r = 1; r < records.size(); ++r) {
        const std::string where = path + ": row " + std::to_string(r + 1);
        if (records[r].size() != header.size()) {
            throw ConfigError(where + ": " + std::to_string(records[r].size()) +
                              " fields, the header has " + std::to_string(header.size()));
        }
        const auto get = [&](int k) { return column[k] < 0 ? std::string() : Trim(records[r][column[k]]); };
        BatchScan scan;
        scan.id = get(0);
        for (int k : {1, 2}) {
            if (!get(k).empty()) scan.inputs.push_back(Resolve(base, get(k)));
        }
        scan.truth = Resolve(base, get(3));
        scan.overrides = SplitOverrides(get(4));
        CheckScan(where, scan, ids);
        manifest.scans.push_back(std::move(scan));
    }
    return manifest;
}

BatchManifest ReadJson(const std::string& path, const std::string& text) {
    using nlohmann::json;
    const json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (root.is_discarded()) throw ConfigError(path + ": not valid JSON");
    if (!root.is_object() || !root.contains("scans") || !root["scans"].is_array()) {
        throw ConfigError(path + ": expected {\"scans\": [...]}");
    }
    BatchManifest manifest;
    manifest.path = path;
    const fs::path base = fs::absolute(path).parent_path();
    std::set<std::string> ids;
    const json& scans = root["scans"];
    for (std::size_t i = 0; i < scans.size(); ++i) {
        const std::string where = path + ": scans[" + std::to_string(i) + "]";
        const json& entry = scans[i];
        if (!entry.is_object()) throw ConfigError(where + ": must be an object");
        BatchScan scan;
        for (const auto& [key, value] : entry.items()) {
            const bool strings = value.is_array() &&
                                 std::all_of(value.begin(), value.end(),
                                             [](const json& v) { return v.is_string(); });
            if (key == "id" && value.is_string()) {
                scan.id = value.get<std::string>();
            } else if (key == "inputs" && strings) {
                for (const json& v : value) scan.inputs.push_back(Resolve(base, v.get<std::string>()));
            } else if (key == "truth" && value.is_string()) {
                scan.truth = Resolve(base, value.get<std::string>());
            } else if (key == "set" && strings) {
                for (const json& v : value) scan.overrides.push_back(v.get<std::string>());
            } else {
                throw ConfigError(where + ": unknown key or wrong type: \"" + key + "\": " +
                                  value.dump() + " (id: string, inputs: [string], truth: string, "
                                                 "set: [string])");
            }
        }
        CheckScan(where, scan, ids);
        manifest.scans.push_back(std::move(scan));
    }
    return manifest;
}

}  // namespace

BatchManifest ReadBatchManifest(const std::string& path) {
    const std::string extension = fs::path(path).extension().string();
    const std::string text = ReadWhole(path);
    if (extension == ".csv") return ReadCsv(path, text);
    if (extension == ".json") return ReadJson(path, text);
    throw ConfigError(path + ": a manifest is .csv or .json, got '" + extension + "'");
}

std::optional<BatchShard> ParseBatchShard(const std::string& text) {
    std::string index_text, count_text, where;
    if (!text.empty()) {
        const auto slash = text.find('/');
        if (slash == std::string::npos) {
            throw ConfigError("batch: shard must be i/n, got \"" + text + "\"");
        }
        index_text = text.substr(0, slash);
        count_text = text.substr(slash + 1);
        where = "batch: shard";
    } else {
        const char* id = std::getenv("SLURM_ARRAY_TASK_ID");
        const char* count = std::getenv("SLURM_ARRAY_TASK_COUNT");
        if (id == nullptr || count == nullptr) return std::nullopt;
        // An array need not start at 0 (--array=1-8): its tasks are counted from its first.
        const char* first = std::getenv("SLURM_ARRAY_TASK_MIN");
        index_text = first == nullptr ? std::string(id)
                                      : std::to_string(std::atol(id) - std::atol(first));
        count_text = count;
        where = "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT:";
    }
    BatchShard shard;
    try {
        std::size_t used_index = 0, used_count = 0;
        shard.index = std::stoi(index_text, &used_index);
        shard.count = std::stoi(count_text, &used_count);
        if (used_index != index_text.size() || used_count != count_text.size()) throw std::exception();
    } catch (const std::exception&) {
        throw ConfigError(where + " must be whole numbers i/n, got \"" + index_text + "/" +
                          count_text + "\"");
    }
    if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
        throw ConfigError(where + " needs 0 <= i < n, got " + std::to_string(shard.index) + "/" +
                          std::to_string(shard.count));
    }
    return shard;
}

}  // namespace pipewall
