#pragma once
// Readers of the command-line arguments the apps share: the camera (--camera) and a
// model-to-camera pose (--gt). No PCL, VTK or OpenCV headers: any app can link them.
#include <hocp/core/camera.h>
#include <hocp/render/mesh.h>

#include <string>
#include <vector>

namespace hocp::apps {

/** \brief The intrinsics of `--camera`: a BOP camera.json (fx, fy, cx, cy and optionally
 *  width, height, which must then match) or "fx,fy,cx,cy", for images of width x height.
 *  \param pixel_center 0.5 for depth images (BOP), 0 for clouds whose pixel (u, v) is at
 *  u, v (PCL's organized clouds).
 *  \throws hocp::Error, std::invalid_argument naming the spec and what is wrong. */
Intrinsics readCameraArg(const std::string& spec, int width, int height, double pixel_center = 0.5);

/** \brief The `--gt` of every tool: a model-to-camera pose from 12 numbers
 *  "R00,R01,...,R22,tx,ty,tz" (R row-major) or 16 numbers of a 4x4 matrix (last row
 *  0 0 0 1), given inline or in a text file (separated by commas, semicolons, brackets or
 *  blanks). R must be a rotation to 1e-3 (it is re-orthonormalised).
 *  \param units of t, as `--gt-units`: "m", "mm", or "auto" (|t| over 20 is millimetres);
 *  with "m", |t| over 20 m is refused as millimetres, with "mm" under 20 mm as metres.
 *  \throws std::invalid_argument naming `key` (and the file) and what is wrong. */
Pose parsePoseArg(const std::string& key, const std::string& spec, const std::string& units = "auto");

/** \brief The pose as its four rows of four numbers: how the tools' JSON writes a pose (and
 *  the 4x4 form --gt reads back). */
std::vector<std::vector<double>> poseRows(const Pose& pose);

/** \brief The help text of `--gt` and `--gt-units`, the same in every tool. */
inline const char* kPoseArgHelp = "model-to-camera pose: 12 numbers R00,R01,...,R22,tx,ty,tz (R row-major) or a 4x4 "
                                  "matrix (16), inline or in a text file";
inline const char* kPoseUnitsHelp = "units of the pose's t: m, mm or auto (default: over 20 is mm)";

/** \brief The length unit of `--units`: "mm", "m" or "auto" (guessed from the model's size).
 *  \throws std::invalid_argument for anything else. */
LengthUnit parseUnitsArg(const std::string& value);

/** \brief hocp::checkModelSize() for a model loaded with `--units`: the message ends with
 *  the `--units` value to give. \throws hocp::Error */
void checkModelUnitsArg(double diameter_m, const std::string& what);

} // namespace hocp::apps
