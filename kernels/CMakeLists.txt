# hardline_kernels: the render engine library, no networking (docs/design.md "Layout").

# The shipped OCIO config is compiled in, so the binary needs no data files at run time.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/color/hardline.ocio HARDLINE_OCIO_CONFIG)
configure_file(color/builtin_config.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/builtin_config.cpp @ONLY)

add_library(hardline_kernels STATIC
  scene/scene_data.cpp
  scene/validate.cpp
  scene/load_scene.cpp
  scene/gltf_loader.cpp
  scene/openmesh_loader.cpp
  scene/builtin_scenes.cpp
  scene/scene.cpp
  scene/volume.cpp
  scene/volume_reader.cpp
  trace/camera.cpp
  trace/shading.cpp
  trace/surface.cpp
  trace/ray_packet.cpp
  trace/shade_packet.cpp
  trace/render_full.cpp
  trace/trace_pixels.cpp
  color/display_transform.cpp
  color/baked_codes.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/builtin_config.cpp
  image/encode.cpp
  image/png_encode.cpp
)
target_include_directories(hardline_kernels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The engine never enables floating-point traps; without this GCC keeps every loop with a
# float compare scalar (the ray queue's bucketing pass ran 4 ms instead of under 1 at 1024x768).
target_compile_options(hardline_kernels PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-trapping-math>)
target_link_libraries(hardline_kernels
  PUBLIC embree TBB::tbb glm::glm
  PRIVATE OpenMeshCore OpenMeshTools TinyGLTF::TinyGLTF PkgConfig::STB OpenImageIO::OpenImageIO
          PkgConfig::OCIO libjpeg-turbo::turbojpeg ZLIB::ZLIB nlohmann_json::nlohmann_json Threads::Threads)
add_subdirectory(features)
# Volumes: OpenVDB only in scene/volume.cpp.
target_sources(hardline_kernels PRIVATE
  trace/transfer_function.cpp
  trace/volume_render.cpp
  trace/volume_scan.cpp
)
target_link_libraries(hardline_kernels PRIVATE OpenVDB::openvdb)
target_sources(hardline_kernels PRIVATE
  sampling/fractal_pattern.cpp
  reconstruct/fractal_reconstruct.cpp
)
target_sources(hardline_kernels PRIVATE
  sampling/priority.cpp
  sampling/ray_queue.cpp
)
target_sources(hardline_kernels PRIVATE
  featurebuf/feature_buffer.cpp
)
target_sources(hardline_kernels PRIVATE
  reconstruct/subsample.cpp
  schedule/adaptive_frame.cpp
  reuse/reproject.cpp
)
target_sources(hardline_kernels PRIVATE
  schedule/post_trace_reserve.cpp
  schedule/feature_cost_book.cpp
  schedule/frame_costs.cpp
  schedule/plan_scale_book.cpp
  schedule/deadline_trace.cpp
  schedule/frame_session.cpp
  schedule/frame_plan_stage.cpp
  schedule/frame_trace_stage.cpp
  schedule/frame_accumulate_stage.cpp
  schedule/frame_subsample.cpp
  schedule/trace_crew.cpp
)
target_sources(hardline_kernels PRIVATE
  schedule/frame_scheduler.cpp
  schedule/still_queue.cpp
)
