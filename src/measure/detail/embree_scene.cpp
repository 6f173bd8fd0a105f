#include "measure/detail/embree_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipewall/error.h"

namespace pipewall::detail {

void CheckMesh(const TriangleMesh& mesh, const std::string& where, const std::string& name) {
    if (mesh.empty()) throw InputError(where + ": " + name + " has no triangles, got 0");
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        if (!mesh.vertices[v].allFinite()) {
            throw InputError(where + ": " + name + " vertex must be finite, got vertex " + std::to_string(v));
        }
    }
    const auto n = static_cast<long long>(mesh.vertices.size());
    for (const auto& tri : mesh.triangles) {
        for (int c = 0; c < 3; ++c) {
            if (tri[c] < 0 || tri[c] >= n) {
                throw InputError(where + ": " + name + " triangle index out of range [0, " +
                                 std::to_string(n) + "), got " + std::to_string(tri[c]));
            }
        }
    }
}

// Embree may call this from its TBB build threads, so it only records; our code throws.
void EmbreeScene::RecordDeviceError(void* user_ptr, RTCError code, const char* message) {
    auto* errors = static_cast<DeviceErrors*>(user_ptr);
    std::lock_guard<std::mutex> lock(errors->mutex);
    if (errors->code == RTC_ERROR_NONE) {
        errors->code = code;
        errors->message = message ? message : "";
    }
}

EmbreeScene::EmbreeScene(const std::vector<const TriangleMesh*>& meshes,
                         const std::vector<std::string>& names, const std::string& where,
                         RTCFilterFunctionN filter)
    : where_(where) {
    for (std::size_t w = 0; w < meshes.size(); ++w) CheckMesh(*meshes[w], where, names[w]);
    double x_min = std::numeric_limits<double>::infinity();
    double x_max = -x_min;
    for (const TriangleMesh* mesh : meshes) {
        for (const auto& v : mesh->vertices) {
            x_min = std::min(x_min, static_cast<double>(v.x()));
            x_max = std::max(x_max, static_cast<double>(v.x()));
        }
    }
    x_offset_ = 0.5 * (x_min + x_max);

    device_.reset(rtcNewDevice(nullptr));
    if (!device_) {
        throw Error(where_ + ": cannot create the Embree device, got error " +
                    std::to_string(rtcGetDeviceError(nullptr)));
    }
    rtcSetDeviceErrorFunction(device_.get(), RecordDeviceError, errors_.get());
    ThrowOnError("device creation");

    scene_.reset(rtcNewScene(device_.get()));
    rtcSetSceneFlags(scene_.get(), RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene_.get(), RTC_BUILD_QUALITY_HIGH);
    for (std::size_t w = 0; w < meshes.size(); ++w) AttachMesh(*meshes[w], static_cast<unsigned>(w), filter);
    ThrowOnError("geometry setup");
}

void EmbreeScene::Commit() {
    rtcCommitScene(scene_.get());
    ThrowOnError("BVH build");
}

void EmbreeScene::AttachMesh(const TriangleMesh& mesh, unsigned geom_id, RTCFilterFunctionN filter) {
    RTCGeometry geom = rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!geom) return;  // the error callback has recorded why
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
    if (vertices && indices) {
        for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
            // Shift in double: the float result is exact near the pipe, whatever its x.
            vertices[3 * v] = static_cast<float>(mesh.vertices[v].x() - x_offset_);
            vertices[3 * v + 1] = mesh.vertices[v].y();
            vertices[3 * v + 2] = mesh.vertices[v].z();
        }
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
            for (int c = 0; c < 3; ++c) indices[3 * t + c] = static_cast<unsigned>(mesh.triangles[t][c]);
        }
        if (filter) rtcSetGeometryIntersectFilterFunction(geom, filter);
        rtcCommitGeometry(geom);
        rtcAttachGeometryByID(scene_.get(), geom, geom_id);
    }
    rtcReleaseGeometry(geom);
}

void EmbreeScene::ThrowOnError(const char* stage) const {
    std::lock_guard<std::mutex> lock(errors_->mutex);
    if (errors_->code != RTC_ERROR_NONE) {
        throw Error(where_ + ": Embree failed during " + stage + ", got error " +
                    std::to_string(errors_->code) + " (" + errors_->message + ")");
    }
}

}  // namespace pipewall::detail
