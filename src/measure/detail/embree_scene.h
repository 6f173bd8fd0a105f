#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::detail {

/// Throws InputError naming `where` and `name` when the mesh has no triangles, a non-finite
/// vertex or an index out of range.
void CheckMesh(const TriangleMesh& mesh, const std::string& where, const std::string& name);

/// An Embree device and one scene of triangle meshes, robust and high-quality, shifted along x by
/// the centre of the meshes' x extent (computed in double) so that float32 keeps full precision
/// for a pipe far from its origin; callers shift their queries by `x_offset()`. Errors that
/// Embree reports (possibly from its build threads) are recorded and thrown by ThrowOnError.
class EmbreeScene {
   public:
    /// Checks every mesh, creates the device and attaches mesh w as geometry w, with `filter` as
    /// its intersection filter when given; commit with Commit(). Throws as CheckMesh, and Error
    /// when Embree fails.
    EmbreeScene(const std::vector<const TriangleMesh*>& meshes, const std::vector<std::string>& names,
                const std::string& where, RTCFilterFunctionN filter = nullptr);

    /// Builds the BVH; throws Error when Embree failed.
    void Commit();
    /// Throws Error naming the stage when Embree has reported an error.
    void ThrowOnError(const char* stage) const;

    RTCScene scene() const { return scene_.get(); }
    double x_offset() const { return x_offset_; }

   private:
    struct DeviceErrors {
        std::mutex mutex;
        RTCError code = RTC_ERROR_NONE;
        std::string message;
    };
    static void RecordDeviceError(void* user_ptr, RTCError code, const char* message);
    void AttachMesh(const TriangleMesh& mesh, unsigned geom_id, RTCFilterFunctionN filter);

    std::string where_;
    double x_offset_ = 0.0;
    // Declared in release order: the scene goes before the device, and the device before the
    // error record its callback writes to.
    std::unique_ptr<DeviceErrors> errors_ = std::make_unique<DeviceErrors>();
    std::unique_ptr<RTCDeviceTy, decltype(&rtcReleaseDevice)> device_{nullptr, rtcReleaseDevice};
    std::unique_ptr<RTCSceneTy, decltype(&rtcReleaseScene)> scene_{nullptr, rtcReleaseScene};
};

}  // namespace pipewall::detail
