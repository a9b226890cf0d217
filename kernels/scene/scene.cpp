#include "scene/scene.h"

#include <chrono>
#include <cstring>
#include <stdexcept>

namespace hardline {

namespace {

std::string embree_error(RTCDevice device, const std::string& what) {
  const RTCError code = rtcGetDeviceError(device);
  return what + " (Embree error " + std::to_string(int(code)) + ")";
}

RTCBuildQuality to_rtc(BvhQuality q) {
  switch (q) {
    case BvhQuality::Low: return RTC_BUILD_QUALITY_LOW;
    case BvhQuality::High: return RTC_BUILD_QUALITY_HIGH;
    default: return RTC_BUILD_QUALITY_MEDIUM;
  }
}

}  // namespace

EmbreeDevice::EmbreeDevice(const std::string& config) {
  device_ = rtcNewDevice(config.empty() ? nullptr : config.c_str());
  if (!device_) throw std::runtime_error("Embree: cannot create a device with config '" + config + "'");
}

EmbreeDevice::~EmbreeDevice() {
  if (device_) rtcReleaseDevice(device_);
}

std::shared_ptr<const Scene> Scene::build(const EmbreeDevice& device, SceneData data, const BvhOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<Scene> scene(new Scene());
  RTCDevice dev = device.get();
  scene->scene_ = rtcNewScene(dev);
  scene->native_ray16_ = rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
  if (!scene->scene_) throw std::runtime_error(embree_error(dev, data.source + ": cannot create an Embree scene"));
  rtcSetSceneBuildQuality(scene->scene_, to_rtc(options.quality));
  rtcSetSceneFlags(scene->scene_, RTC_SCENE_FLAG_NONE);

  for (size_t m = 0; m < data.meshes.size(); ++m) {
    const TriangleMesh& mesh = data.meshes[m];
    RTCGeometry geom = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!geom) throw std::runtime_error(embree_error(dev, data.source + ": cannot create an Embree geometry"));
    rtcSetGeometryBuildQuality(geom, to_rtc(options.quality));
    // Embree-owned buffers: Embree pads them for its 16-byte vertex loads, which a shared
    // std::vector<glm::vec3> would not guarantee for the last vertex.
    auto* verts = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                              3 * sizeof(float), mesh.positions.size()));
    auto* tris = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                3 * sizeof(unsigned), mesh.triangles.size()));
    if (!verts || !tris) {
      rtcReleaseGeometry(geom);
      throw std::runtime_error(embree_error(dev, data.source + ": out of memory for mesh '" + mesh.name + "'"));
    }
    std::memcpy(verts, mesh.positions.data(), mesh.positions.size() * sizeof(glm::vec3));
    std::memcpy(tris, mesh.triangles.data(), mesh.triangles.size() * sizeof(glm::uvec3));
    const bool glass = mesh.material >= 0 && size_t(mesh.material) < data.materials.size() &&
                       data.materials[size_t(mesh.material)].kind == MaterialKind::Glass;
    rtcSetGeometryMask(geom, glass ? kMaskGlass : kMaskOpaque);
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(scene->scene_, geom, unsigned(m));
    rtcReleaseGeometry(geom);
    scene->triangles_ += mesh.triangles.size();
  }
  rtcCommitScene(scene->scene_);
  if (rtcGetDeviceError(dev) != RTC_ERROR_NONE)
    throw std::runtime_error(embree_error(dev, data.source + ": BVH build failed"));
  scene->bounds_ = data.bounds();
  scene->data_ = std::move(data);
  scene->bvh_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return scene;
}

Scene::~Scene() {
  if (scene_) rtcReleaseScene(scene_);
}

}  // namespace hardline
