#pragma once
// Range check for integers read from JSON. nlohmann's get<int>() casts a float or a wider
// integer without checking: undefined behaviour for 1e20 (fuzz/README.md). Header-only,
// for the readers that already use nlohmann::json (BOP files, the .ihf header).
#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>
#include <type_traits>

namespace hocp {

/** \brief Whether get<T>() of the number `v` is defined: true for non-numbers (json's
 *  own type error follows) and for a float in range (truncated, as get<T>() does). */
template <typename T>
bool jsonIntegerFits(const nlohmann::json& v)
{
  static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>);
  using L = std::numeric_limits<T>;
  if (v.is_number_unsigned())
    return v.get<std::uint64_t>() <= std::uint64_t(L::max());
  if (v.is_number_integer())
    return v.get<std::int64_t>() >= std::int64_t(L::min()) && v.get<std::int64_t>() <= std::int64_t(L::max());
  if (v.is_number_float())
    return v.get<double>() > double(L::min()) - 1.0 && v.get<double>() < double(L::max()) + 1.0;
  return true;
}

} // namespace hocp
