# detect: detection without a box (issue 19): proposals from the depth image (PCL's
# organized plane and connected-component segmentation), each registered by the forests,
# refined and scored, suppressed to one answer per instance, with a calibrated confidence.
hocp_add_module(detection
  SOURCES src/proposals.cpp src/detector.cpp src/calibration.cpp src/evaluation.cpp
  PUBLIC_DEPS HoCP::registration HoCP::refine
  PRIVATE_DEPS pcl_segmentation pcl_features nlohmann_json::nlohmann_json)
