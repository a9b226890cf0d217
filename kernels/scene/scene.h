#pragma once
// A resident scene: the plain SceneData plus its Embree BVH, built once and kept.
#include <memory>
#include <vector>
#include <string>

#include <embree3/rtcore.h>

#include "scene/scene_data.h"

namespace hardline {

// One Embree device per process; the owner (main, the server) creates it and passes it down.
class EmbreeDevice {
 public:
  explicit EmbreeDevice(const std::string& config = "");
  ~EmbreeDevice();
  EmbreeDevice(const EmbreeDevice&) = delete;
  EmbreeDevice& operator=(const EmbreeDevice&) = delete;
  RTCDevice get() const { return device_; }

 private:
  RTCDevice device_ = nullptr;
};

// Geometry masks: shadow and AO rays ask for opaque geometry only, so glass casts no
// shadow (a cheap stand-in for light passing through it); camera and glass rays see all.
constexpr unsigned kMaskOpaque = 1u;
constexpr unsigned kMaskGlass = 2u;

enum class BvhQuality { Low, Medium, High };

struct BvhOptions {
  // MEDIUM renders as fast as HIGH on the shared meshes and builds 4-5x faster (TOOLCHAIN.md).
  BvhQuality quality = BvhQuality::Medium;
};

class Scene {
 public:
  // Builds the BVH over data's meshes (one Embree geometry per mesh, geomID == mesh index).
  static std::shared_ptr<const Scene> build(const EmbreeDevice& device, SceneData data,
                                            const BvhOptions& options = {});
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  RTCScene rtc() const { return scene_; }
  const SceneData& data() const { return data_; }
  const Bounds& bounds() const { return bounds_; }
  size_t triangle_count() const { return triangles_; }
  double bvh_build_ms() const { return bvh_ms_; }
  // Whether Embree traces 16-wide packets natively on this CPU (AVX-512) rather than
  // emulating them (trace/ray_packet.h splits them into two 8-wide packets then).
  bool native_ray16() const { return native_ray16_; }

 private:
  Scene() = default;
  SceneData data_;
  Bounds bounds_;
  size_t triangles_ = 0;
  double bvh_ms_ = 0.0;
  bool native_ray16_ = false;
  RTCScene scene_ = nullptr;
};

}  // namespace hardline
