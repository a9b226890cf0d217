#pragma once
// Ray priority (paper §4.2, eq. 2): p_ray = sum_{i+j<=2} a_ij p_feat^i p_patt^j, the
// second-order Taylor map of feature priority and pattern priority.
#include <stdexcept>
#include <string>

namespace hardline {

struct PriorityMap {
  // The paper's "simple choice" is a20 = a02 = 0 and the others 0.5 +- 0.2; for images
  // with few homogeneous areas it raises the pattern's weight a01. The SciVis look (AO and
  // shadows everywhere) is such an image: at equal rays on the shared meshes, a01 = 1 and
  // a11 = 0 gave a higher SSIM and a lower FLIP than 0.5 everywhere on 6 views of 3 meshes
  // at 0.6 % and 1.2 % rays (e.g. the Buddha at 1.2 %: FLIP 0.0276 -> 0.0242). In
  // threshold mode -a00 is the threshold; -0.55 traces levels 0-2 of homogeneous areas
  // (1/16 of their pixels), levels 0-5 of a primary feature and 0-4 of a medium one
  // (p_feat 0.5). In budget mode a00 does not change the order.
  float a00 = -0.55f;
  float a10 = 0.5f;
  float a01 = 1.0f;
  float a11 = 0.0f;
  float a20 = 0.0f;
  float a02 = 0.0f;

  float operator()(float p_feat, float p_patt) const {
    return a00 + a10 * p_feat + a01 * p_patt + a11 * p_feat * p_patt + a20 * p_feat * p_feat +
           a02 * p_patt * p_patt;
  }
  // The map's range over the unit square, for bucketing (evaluated on a fine grid, so any
  // user-set a_ij is covered).
  void range(float& lo, float& hi) const;
};

// The default for volume scenes. Direct volume rendering has detail wherever the transfer
// function is steep, not only along the iso-surfaces' lines, so the pattern weighs more
// still (paper §4.2 on semi-transparent images): at equal rays (1 %, plan at 1/4) on two
// views each of the three CT volumes, a10 = 0.25 and a01 = 1.5 beat the mesh default in
// SSIM and FLIP on five and tied on one (head at 30°: SSIM 0.9358 -> 0.9379, FLIP 0.0290 ->
// 0.0269), where on the meshes they lost SSIM at 1.2 %. a00 scales with a01, so threshold
// mode traces the same levels of homogeneous areas as with the mesh map.
inline PriorityMap volume_priority_map() { return PriorityMap{-0.825f, 0.25f, 1.5f, 0.0f, 0.0f, 0.0f}; }
inline PriorityMap default_priority_map(bool volume_scene) {
  return volume_scene ? volume_priority_map() : PriorityMap{};
}

// "a00,a10,a01,a11,a20,a02"; throws std::invalid_argument naming the problem.
PriorityMap parse_alpha(const std::string& text);

}  // namespace hardline
