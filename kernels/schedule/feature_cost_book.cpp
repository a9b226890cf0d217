#include "schedule/feature_cost_book.h"

#include <iterator>

namespace hardline {

FeatureStageNs& FeatureCostBook::at(int scale) {
  const auto [it, fresh] = by_scale_.try_emplace(scale);
  if (fresh && it != by_scale_.begin()) it->second = std::prev(it)->second;
  return it->second;
}

}  // namespace hardline
