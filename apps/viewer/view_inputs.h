#pragma once
// Argument readers of hocp_view that do not need VTK: the camera (as hocp_register reads
// it), a ground-truth pose and a screenshot size. Kept apart from the viewer so that they
// can be shared with other apps without pulling in PCL's visualization headers.
#include "../cli.h"

#include <hocp/render/camera.h>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace hocp::apps {

/** \brief A BOP camera.json (fx, fy, cx, cy and optionally width, height) or "fx,fy,cx,cy",
 *  for images of width x height. Same rules as hocp_register's --camera (this is a copy of
 *  its reader, which lives in hocp_register.cpp). \throws hocp::Error,
 *  std::invalid_argument naming the spec. */
inline Intrinsics readCamera(const std::string& spec, int width, int height)
{
  Intrinsics K;
  K.width = width;
  K.height = height;
  if (std::filesystem::exists(spec)) {
    std::ifstream f(spec);
    try {
      const nlohmann::json j = nlohmann::json::parse(f);
      K.fx = j.at("fx").get<double>();
      K.fy = j.at("fy").get<double>();
      K.cx = j.at("cx").get<double>();
      K.cy = j.at("cy").get<double>();
      if (j.contains("width") && (j.at("width").get<int>() != width || j.at("height").get<int>() != height))
        throw Error("camera '" + spec + "' is for " + std::to_string(j.at("width").get<int>()) + "x" +
                    std::to_string(j.at("height").get<int>()) + " images, the scene is " +
                    std::to_string(width) + "x" + std::to_string(height));
    }
    catch (const nlohmann::json::exception& e) {
      throw Error("camera file '" + spec + "': " + e.what());
    }
  }
  else {
    std::vector<double> v;
    std::stringstream ss(spec);
    for (std::string item; std::getline(ss, item, ',');)
      v.push_back(cli::Args::parseNumber("--camera", item));
    if (v.size() != 4)
      throw std::invalid_argument("--camera: '" + spec + "' is neither a file nor fx,fy,cx,cy");
    K.fx = v[0];
    K.fy = v[1];
    K.cx = v[2];
    K.cy = v[3];
  }
  K.validate();
  return K;
}

/** \brief A model-to-camera pose from "R00,R01,...,R22,tx,ty,tz" (12 numbers, R row-major,
 *  t in metres) or from a text file holding a 4x4 matrix (16 numbers, last row 0 0 0 1).
 *  R must be a rotation to 1e-3 (it is then re-orthonormalised); |t| over 20 m is refused
 *  as millimetres. \throws std::invalid_argument naming `key` and what is wrong. */
inline Pose parsePose(const std::string& key, const std::string& spec)
{
  std::vector<double> v;
  const bool file = std::filesystem::is_regular_file(spec);
  if (file) {
    std::ifstream f(spec);
    std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    for (char& c : text)
      if (c == ',' || c == ';' || c == '[' || c == ']')
        c = ' ';
    std::stringstream ss(text);
    for (std::string item; ss >> item;)
      v.push_back(cli::Args::parseNumber(key + " file '" + spec + "'", item));
    if (v.size() != 16)
      throw std::invalid_argument(key + " file '" + spec + "' holds " + std::to_string(v.size()) +
                                  " numbers, not a 4x4 matrix (16)");
    if (std::abs(v[12]) > 1e-6 || std::abs(v[13]) > 1e-6 || std::abs(v[14]) > 1e-6 || std::abs(v[15] - 1) > 1e-6)
      throw std::invalid_argument(key + " file '" + spec + "': the last row must be 0 0 0 1");
    v = {v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10], v[3], v[7], v[11]};
  }
  else {
    if (spec.find(',') == std::string::npos)
      throw std::invalid_argument(key + ": no file '" + spec + "' (nor 12 numbers R00,...,R22,tx,ty,tz)");
    std::stringstream ss(spec);
    for (std::string item; std::getline(ss, item, ',');)
      v.push_back(cli::Args::parseNumber(key, item));
    if (v.size() != 12)
      throw std::invalid_argument(key + ": '" + spec + "' is neither a file nor 12 numbers R00,...,R22,tx,ty,tz (" +
                                  std::to_string(v.size()) + " numbers)");
  }
  const std::string what = file ? key + " file '" + spec + "'" : key;
  for (double x : v)
    if (!std::isfinite(x))
      throw std::invalid_argument(what + ": not a finite number");
  Eigen::Matrix3d R;
  R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  const Eigen::Vector3d t(v[9], v[10], v[11]);
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0)
    throw std::invalid_argument(what + ": R is not a rotation matrix (row-major, orthonormal, det +1)");
  if (t.norm() > 20)
    throw std::invalid_argument(what + ": t is " + std::to_string(t.norm()) +
                                " from the camera; give it in metres, not millimetres");
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix();
  pose.translation() = t;
  return pose;
}

/** \brief "WxH" with both sides in 16..8192. \throws std::invalid_argument. */
inline std::pair<int, int> parseSize(const std::string& key, const std::string& spec)
{
  const auto x = spec.find_first_of("xX");
  if (x == std::string::npos)
    throw std::invalid_argument(key + ": '" + spec + "' is not WxH (e.g. 800x600)");
  const double w = cli::Args::parseNumber(key, spec.substr(0, x));
  const double h = cli::Args::parseNumber(key, spec.substr(x + 1));
  if (w != std::floor(w) || h != std::floor(h) || w < 16 || h < 16 || w > 8192 || h > 8192)
    throw std::invalid_argument(key + ": '" + spec + "' needs whole sides of 16 to 8192 pixels");
  return {int(w), int(h)};
}

} // namespace hocp::apps
