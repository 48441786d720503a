#pragma once
// The .ihf header's side of the training options' field table (training_fields.cpp).
#include <hocp/core/json_range.h>
#include <hocp/registration/ihf_model.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

namespace hocp::detail {

/** One value of the header, checked: json's get<int>() (and <float>, <std::uint64_t>)
 *  casts without a range check, undefined behaviour for "N": 1e20 (found by
 *  fuzz/fuzz_forest_load), so numbers are range-checked; a descriptor choice is read by its
 *  name. \throws hocp::Error "<what> is out of range (...)" / "has the wrong type" / an
 *  unknown choice. The one reader of header values: the field table's and model_io's. */
template <typename T>
T headerValue(const nlohmann::json& v, const std::string& what)
{
  if constexpr (std::is_enum_v<T>) {
    if (!v.is_string())
      throw Error(what + " has the wrong type");
    try {
      return choiceNamed<T>(v.get<std::string>(), what);
    }
    catch (const Error& e) { // a file from a newer build must not load as another descriptor
      throw Error(std::string(e.what()) + " (a file from a newer build?)");
    }
  }
  else {
    bool in_range = true;
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>)
      in_range = jsonIntegerFits<T>(v);
    else if constexpr (std::is_same_v<T, float>)
      in_range = !v.is_number_float() || std::abs(v.get<double>()) <= double(std::numeric_limits<float>::max());
    if (!in_range)
      throw Error(what + " is out of range (" + v.dump() + ")");
    try {
      return v.get<T>();
    }
    catch (const nlohmann::json::exception&) {
      throw Error(what + " has the wrong type");
    }
  }
}

/** Writes every field of the table that applies to `o` at its key (nested: "hocp/g" is
 *  header["hocp"]["g"]). */
void writeTrainingFields(const IhfTrainingOptions& o, nlohmann::json& header);
/** Reads every field of the table; a missing field that is not optional, a value of the
 *  wrong type or out of range, or an unknown choice throws, naming `path` and the key. */
void readTrainingFields(const nlohmann::json& header, IhfTrainingOptions& o, const std::string& path);

} // namespace hocp::detail
