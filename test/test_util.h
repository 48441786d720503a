#pragma once
// What the library's tests share: checking that a call is refused with a hocp::Error whose
// message names the input and the fault (doc/reliability.md).
#include <hocp/core/camera.h> // hocp::Error, hocp::Pose

#include <Eigen/Geometry>

#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <string>
#include <utility>

namespace hocp::test {

/** \brief The angle (degrees) of the rotation between two poses. */
inline double rotationErrorDeg(const Pose& a, const Pose& b)
{
  const Eigen::AngleAxisd d(a.linear().transpose() * b.linear());
  return std::abs(d.angle()) * 180.0 / M_PI;
}

/** \brief The message of the hocp::Error that `f()` throws, or "(no hocp::Error)". */
template <typename F>
std::string errorOf(F&& f)
{
  try {
    std::forward<F>(f)();
  }
  catch (const Error& e) {
    return e.what();
  }
  return "(no hocp::Error)";
}

/** \brief Expects `f()` to throw a hocp::Error whose message contains every one of `parts`. */
template <typename F>
void expectErrorMentioning(F&& f, std::initializer_list<std::string> parts)
{
  const std::string message = errorOf(std::forward<F>(f));
  for (const std::string& part : parts)
    EXPECT_NE(message.find(part), std::string::npos) << "expected '" << part << "' in: " << message;
}

} // namespace hocp::test
