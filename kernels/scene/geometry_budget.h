#pragma once
// What a file's vertices and triangles will cost once read, counted by a loader as it scans
// (glTF instances, PLY/OBJ/OFF polygon fans) and checked against LoadOptions' limits before
// the memory is allocated; past one, a SceneError naming the file and the limit's option.
#include <cstdint>
#include <string>
#include <utility>

#include "scene/load_scene.h"

namespace hardline {

class GeometryBudget {
 public:
  // `counted`: how the loader counts, for the message (" (instances counted)").
  GeometryBudget(const std::string& source, const LoadOptions& options, std::string vertices_counted,
                 std::string triangles_counted)
      : source_(source), options_(options), vertices_counted_(std::move(vertices_counted)),
        triangles_counted_(std::move(triangles_counted)) {}
  void add_vertices(uint64_t n) {
    vertices_ += n;
    if (vertices_ > options_.max_vertices)
      throw SceneError(source_, "has at least " + std::to_string(vertices_) + " vertices" + vertices_counted_ +
                                    ", over the limit of " + std::to_string(options_.max_vertices) + " (--max-vertices)");
  }
  void add_triangles(uint64_t n) {
    triangles_ += n;
    if (triangles_ > options_.max_triangles)
      throw SceneError(source_, "has at least " + std::to_string(triangles_) + " triangles" + triangles_counted_ +
                                    ", over the limit of " + std::to_string(options_.max_triangles) +
                                    " (--max-triangles)");
  }
  void add_polygon(uint64_t corners) { add_triangles(corners >= 3 ? corners - 2 : 0); }  // its fan

 private:
  const std::string& source_;
  const LoadOptions& options_;
  std::string vertices_counted_, triangles_counted_;
  uint64_t vertices_ = 0, triangles_ = 0;
};

}  // namespace hardline
