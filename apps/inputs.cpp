#include "inputs.h"

#include "cli.h"

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace hocp::apps {

Intrinsics readCameraArg(const std::string& spec, int width, int height, double pixel_center)
{
  Intrinsics K;
  K.width = width;
  K.height = height;
  K.pixel_center = pixel_center;
  if (std::filesystem::is_regular_file(spec)) {
    std::ifstream f(spec);
    try {
      const nlohmann::json j = nlohmann::json::parse(f);
      K.fx = j.at("fx").get<double>();
      K.fy = j.at("fy").get<double>();
      K.cx = j.at("cx").get<double>();
      K.cy = j.at("cy").get<double>();
      if (j.contains("width") || j.contains("height")) {
        const double w = j.at("width").get<double>(), h = j.at("height").get<double>();
        if (w != width || h != height)
          throw Error("camera '" + spec + "' is for " + std::to_string(w) + "x" + std::to_string(h) +
                      " images, the depth image is " + std::to_string(width) + "x" + std::to_string(height));
      }
    }
    catch (const nlohmann::json::exception& e) {
      throw Error("camera file '" + spec + "': " + e.what());
    }
  }
  else {
    if (spec.find(',') == std::string::npos)
      throw Error("camera file '" + spec + "' does not exist (or give --camera fx,fy,cx,cy)");
    std::vector<double> v;
    std::stringstream ss(spec);
    for (std::string item; std::getline(ss, item, ',');)
      v.push_back(cli::parseNumber("--camera", item));
    if (v.size() != 4)
      throw std::invalid_argument("--camera: '" + spec + "' is neither a file nor fx,fy,cx,cy");
    K.fx = v[0];
    K.fy = v[1];
    K.cx = v[2];
    K.cy = v[3];
  }
  try {
    K.validate();
  }
  catch (const Error& e) { // name the argument: "invalid intrinsics" alone does not say which
    throw Error("--camera '" + spec + "': " + e.what());
  }
  return K;
}

Pose parsePoseArg(const std::string& key, const std::string& spec, const std::string& units)
{
  if (units != "m" && units != "mm" && units != "auto")
    throw std::invalid_argument(key + "-units must be mm, m or auto, not '" + units + "'");
  const bool file = std::filesystem::is_regular_file(spec);
  const std::string what = file ? key + " file '" + spec + "'" : key;
  std::string text = spec;
  if (file) {
    std::ifstream f(spec);
    text.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  else if (spec.find(',') == std::string::npos)
    throw std::invalid_argument(key + ": no file '" + spec + "' (nor 12 numbers R00,...,R22,tx,ty,tz)");
  for (char& c : text)
    if (c == ',' || c == ';' || c == '[' || c == ']')
      c = ' ';
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string item; ss >> item;)
    v.push_back(cli::parseNumber(what, item));

  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  if (v.size() == 16) {
    if (std::abs(v[12]) > 1e-6 || std::abs(v[13]) > 1e-6 || std::abs(v[14]) > 1e-6 || std::abs(v[15] - 1) > 1e-6)
      throw std::invalid_argument(what + ": the last row of a 4x4 pose must be 0 0 0 1");
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    t << v[3], v[7], v[11];
  }
  else if (v.size() == 12) {
    R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
    t << v[9], v[10], v[11];
  }
  else
    throw std::invalid_argument(what + ": expected 12 numbers R00,...,R22,tx,ty,tz or a 4x4 matrix (16), got " +
                                std::to_string(v.size()));
  if (!R.allFinite() || !t.allFinite())
    throw std::invalid_argument(what + ": not a finite number");
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0)
    throw std::invalid_argument(what + ": R is not a rotation matrix (row-major, orthonormal, det +1)");
  if (units == "m" && t.norm() > 20)
    throw std::invalid_argument(what + ": t is " + std::to_string(t.norm()) + " m from the camera with " + key +
                                "-units m: it is probably millimetres (give " + key + "-units mm or auto)");
  if (units == "mm" && t.norm() < 50)
    throw std::invalid_argument(what + ": t is " + std::to_string(t.norm()) + " mm from the camera with " + key +
                                "-units mm: it is probably metres (give " + key + "-units m or auto)");
  if (units == "mm" || (units == "auto" && t.norm() > 20))
    t *= 1e-3;
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix();
  pose.translation() = t;
  return pose;
}

LengthUnit parseUnitsArg(const std::string& value)
{
  if (value == "mm")
    return LengthUnit::Millimetres;
  if (value == "m")
    return LengthUnit::Metres;
  if (value == "auto")
    return LengthUnit::Auto;
  throw std::invalid_argument("--units must be mm, m or auto, not '" + value + "'");
}

void checkModelUnitsArg(double diameter_m, const std::string& what)
{
  checkModelSize(diameter_m, what, "give --units m or auto", "give --units mm or auto");
}

std::vector<std::vector<double>> poseRows(const Pose& pose)
{
  std::vector<std::vector<double>> rows(4, std::vector<double>(4));
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      rows[std::size_t(r)][std::size_t(c)] = pose(r, c);
  return rows;
}

} // namespace hocp::apps
