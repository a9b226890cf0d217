# Feature lines: sources added to the engine library.
target_sources(hardline_kernels PRIVATE
  feature_lines.cpp
  feature_mesh.cpp
  curvature.cpp
  isolines.cpp
  view_lines.cpp
  ridges_valleys.cpp
  visibility.cpp
  mesh_prep.cpp
  view_independent.cpp
  line_drawing.cpp
  volume_isosurface.cpp
)
