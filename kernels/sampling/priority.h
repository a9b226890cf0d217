#pragma once
// Ray priority (paper §4.2, eq. 2): p_ray = sum_{i+j<=2} a_ij p_feat^i p_patt^j, the
// second-order Taylor map of feature priority and pattern priority.
#include <stdexcept>
#include <string>

namespace hardline {

struct PriorityMap {
  // Paper defaults: a20 = a02 = 0, the others 0.5 +- 0.2. In threshold mode -a00 is the
  // threshold; -0.3 traces levels 0-2 of homogeneous areas (1/16 of their pixels), all of a
  // primary feature and levels 0-5 of a medium one (p_feat 0.5).
  float a00 = -0.3f;
  float a10 = 0.5f;
  float a01 = 0.5f;
  float a11 = 0.5f;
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

// "a00,a10,a01,a11,a20,a02"; throws std::invalid_argument naming the problem.
PriorityMap parse_alpha(const std::string& text);

}  // namespace hardline
