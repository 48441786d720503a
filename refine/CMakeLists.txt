# refine: refinement on the depth image (projective point-to-plane ICP), the
# occlusion-aware score and the hypothesis pool; used after any method (doc/refine.md).
hocp_add_module(refine
  SOURCES src/surface_samples.cpp src/visible_samples.cpp src/projective_icp.cpp src/occlusion_score.cpp src/hypothesis_pool.cpp
  PUBLIC_DEPS HoCP::render)
