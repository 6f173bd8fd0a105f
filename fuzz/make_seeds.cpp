// Writes the fuzz targets' seed corpus: `pipewall_fuzz_seeds OUT SAMPLES_DIR REAL_DATA_DIR`.
// For each target OUT/<target>/ gets small valid inputs made by pipewall's own writers and
// encoders, and the first 64 KiB of every file of its format under the two folders (the header
// and the first records: enough for the fuzzer to learn the format without slowing it down).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/stream/frame_codec.h"
#include "pipewall/stream/synthetic_frame.h"
#include "pipewall/synth/synth_pipe.h"

namespace fs = std::filesystem;
using namespace pipewall;

namespace {

constexpr std::size_t kSeedBytes = 64 << 10;

void WriteBytes(const fs::path& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string Head(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::string bytes(kSeedBytes, '\0');
    in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    bytes.resize(static_cast<std::size_t>(in.gcount()));
    return bytes;
}

std::string Contents(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::string Message(const std::vector<std::uint8_t>& message) {
    return std::string(message.begin(), message.end());
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 4) {
        std::cerr << "usage: pipewall_fuzz_seeds OUT SAMPLES_DIR REAL_DATA_DIR\n";
        return 2;
    }
    const fs::path out = argv[1];
    const std::map<std::string, std::vector<std::string>> targets_of = {
        {".ply", {"ply", "ply_mesh"}}, {".pcd", {"pcd"}},  {".obj", {"obj"}},
        {".stl", {"stl"}},             {".xyz", {"xyz"}},  {".csv", {"csv"}},
        {".exr", {"exr_map"}},         {".json", {"pipeline_json"}}};
    for (const auto& [extension, targets] : targets_of) {
        for (const auto& target : targets) fs::create_directories(out / target);
    }
    for (const char* target : {"decode_frame", "merger"}) fs::create_directories(out / target);

    // The real files and the samples, cut to their first 64 KiB.
    std::size_t copied = 0;
    for (const char* root : {argv[2], argv[3]}) {
        if (!fs::exists(root)) continue;
        for (const auto& entry : fs::recursive_directory_iterator(root)) {
            const auto found = targets_of.find(entry.path().extension().string());
            if (!entry.is_regular_file() || found == targets_of.end()) continue;
            const std::string name = "file_" + std::to_string(copied++) + entry.path().extension().string();
            for (const auto& target : found->second) WriteBytes(out / target / name, Head(entry.path()));
        }
    }

    // Small complete files of every writer: clouds with and without normals, meshes, a map.
    SynthParams p;
    p.length = 4.0;
    p.outer_radius = 40.0;
    p.wall = 5.0;
    p.points = 400;
    p.end_outlier_clusters = 0;  // a few hundred points cannot also carry synth's ~1,100 cluster points
    p.holes = 0;
    p.outer_pits = 0;
    p.inner_pits = 0;
    const SynthPipe pipe = GenerateSynthPipe(p);
    PointCloud with_normals = pipe.scan.cloud;
    with_normals.normals.assign(with_normals.size(), Eigen::Vector3f::UnitY());
    const fs::path scratch = out / "scratch";
    fs::create_directories(scratch);
    for (const char* extension : {".ply", ".pcd"}) {
        const std::string base = (scratch / "cloud").string() + extension;
        WritePointCloud(base, pipe.scan.cloud);
        const std::string normals = (scratch / "normals").string() + extension;
        WritePointCloud(normals, with_normals);
        for (const auto& target : targets_of.at(extension)) {
            WriteBytes(out / target / (std::string("cloud") + extension), Contents(base));
            WriteBytes(out / target / (std::string("normals") + extension), Contents(normals));
        }
    }
    // The text formats have no writer: the reader's two layouts, with a header line for CSV.
    for (const auto& [extension, separator, header] :
         {std::tuple<const char*, const char*, const char*>{".xyz", " ", ""},
          {".csv", ",", "x,y,z\n"}}) {
        std::ostringstream base, normals;
        base << header;
        for (std::size_t i = 0; i < pipe.scan.cloud.size(); ++i) {
            const Eigen::Vector3f& q = pipe.scan.cloud.points[i];
            base << q.x() << separator << q.y() << separator << q.z() << '\n';
            normals << q.x() << separator << q.y() << separator << q.z() << separator << 0 << separator
                    << 1 << separator << 0 << '\n';
        }
        for (const auto& target : targets_of.at(extension)) {
            WriteBytes(out / target / (std::string("cloud") + extension), base.str());
            WriteBytes(out / target / (std::string("normals") + extension), normals.str());
        }
    }
    TriangleMesh mesh;
    const std::size_t triangles = std::min<std::size_t>(200, pipe.walls.triangles.size());
    mesh.vertices = pipe.walls.vertices;
    mesh.triangles.assign(pipe.walls.triangles.begin(), pipe.walls.triangles.begin() + triangles);
    for (const char* extension : {".ply", ".obj", ".stl"}) {
        const std::string path = (scratch / "mesh").string() + extension;
        WriteMesh(path, mesh);
        for (const auto& target : targets_of.at(extension)) {
            WriteBytes(out / target / (std::string("mesh") + extension), Contents(path));
        }
    }
    ThicknessMap map = ThicknessMap::Empty(MapGrid{0.25, 0.5, 8, 36}, true);
    for (std::size_t i = 0; i < map.grid.size(); ++i) map.thickness[i] = 5.0f + 0.01f * i;
    WriteThicknessExr((out / "exr_map" / "map.exr").string(), map);
    WriteBytes(out / "pipeline_json" / "defaults.json", PipelineConfigJson(PipelineConfig{}));
    WriteBytes(out / "pipeline_json" / "overrides.json",
               "map.dx=0.25\nfilters.voxelgrid.leaf_size=1.0\nreconstruction.grid_resolution=300\n"
               "limits.memory_gib=2\n");

    // Frames: a small synthetic depth camera in every codec, and a merger session of them.
    SyntheticFrameParams params;
    params.width = 32;
    params.height = 24;
    params.intrinsics = CameraIntrinsics{26.25, 26.25, 16.0, 12.0};
    Frame frame = MakeSyntheticFrame(params);
    std::string session;
    const std::uint64_t instant = 1'700'000'000'000'000'000 / 33'333'333;
    for (const FrameCodec codec :
         {FrameCodec::kPointsZstd, FrameCodec::kDepthZstd, FrameCodec::kDepthQuantizedZstd}) {
        CodecParams codec_params;
        codec_params.codec = codec;
        WriteBytes(out / "decode_frame" / (FrameCodecName(codec) + ".msg"),
                   Message(EncodeFrame(frame, codec_params)));
        for (std::uint32_t camera = 0; camera < 3; ++camera) {
            frame.camera_id = camera;
            frame.sequence = instant + static_cast<std::uint64_t>(codec);
            const std::string message = Message(EncodeFrame(frame, codec_params));
            const auto length = static_cast<std::uint16_t>(message.size());
            session.append(reinterpret_cast<const char*>(&length), 2);
            session += message;
        }
    }
    frame.organized = false;
    frame.points.erase(std::remove_if(frame.points.begin(), frame.points.end(),
                                      [](const Eigen::Vector3f& q) { return !q.allFinite(); }),
                       frame.points.end());
    frame.width = static_cast<int>(frame.points.size());
    frame.height = 1;
    CodecParams points;
    points.codec = FrameCodec::kPointsZstd;
    WriteBytes(out / "decode_frame" / "unorganized.msg", Message(EncodeFrame(frame, points)));
    WriteBytes(out / "merger" / "session.msgs", session);
    fs::remove_all(scratch);
    std::cout << "seed corpus in " << out << ": " << copied << " real and sample files\n";
    return 0;
}
