# What every module shares: Error, intrinsics, poses, images and boxes, atomic files, JSON
# range checks, the stage clock. No PCL: a user of these types pulls in Eigen alone.
hocp_add_module(core
  SOURCES src/camera.cpp src/atomic_file.cpp
  PUBLIC_DEPS Eigen3::Eigen)
