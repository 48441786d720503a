#pragma once
// hocp_view's colours (0-255 RGB), kept apart from VTK so that the test that reads the
// screenshot back uses the same ones.
#include <array>
#include <cstddef>
#include <cstdint>

namespace hocp::apps {

using ViewColour = std::array<std::uint8_t, 3>;

constexpr ViewColour kViewOutput = {0, 255, 0};   ///< the returned pose
constexpr ViewColour kViewTruth = {40, 110, 255}; ///< --gt

/** \brief Iteration `k` of `n` when iteration `output` is returned (drawn in kViewOutput):
 *  the other iterations, in order, go from dim to bright orange, each its own colour. */
inline ViewColour iterationColour(std::size_t k, std::size_t output, std::size_t n)
{
  const std::size_t others = n > 1 ? n - 1 : 1;
  const std::size_t rank = k < output ? k : k - 1; // place among the iterations drawn in orange
  const double f = others > 1 ? double(rank) / double(others - 1) : 1.0;
  return {std::uint8_t(110 + 145 * f), std::uint8_t(50 + 130 * f), 0};
}

} // namespace hocp::apps
