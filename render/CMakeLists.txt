hocp_add_module(render
  SOURCES src/mesh.cpp src/rasterizer.cpp src/view_sphere.cpp
          src/pcl_conversions.cpp src/synthetic.cpp
          src/sensor_model.cpp src/scene.cpp src/cloud_renderer.cpp
  PUBLIC_DEPS HoCP::core pcl_common
  PRIVATE_DEPS pcl_io pcl_kdtree)
