#pragma once
// Argument readers of hocp_view that do not need VTK: the screenshot size, and (from
// ../inputs.h, shared with the other apps) the camera and a ground-truth pose.
#include "../cli.h"
#include "../inputs.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace hocp::apps {

/** \brief "WxH" with both sides in 16..8192. \throws std::invalid_argument. */
inline std::pair<int, int> parseSize(const std::string& key, const std::string& spec)
{
  const auto x = spec.find_first_of("xX");
  if (x == std::string::npos)
    throw std::invalid_argument(key + ": '" + spec + "' is not WxH (e.g. 800x600)");
  const double w = cli::parseNumber(key, spec.substr(0, x));
  const double h = cli::parseNumber(key, spec.substr(x + 1));
  if (w != std::floor(w) || h != std::floor(h) || w < 16 || h < 16 || w > 8192 || h > 8192)
    throw std::invalid_argument(key + ": '" + spec + "' needs whole sides of 16 to 8192 pixels");
  return {int(w), int(h)};
}

} // namespace hocp::apps
