#pragma once
// The .ihf header's side of the training options' field table (training_fields.cpp).
#include <hocp/registration/ihf_model.h>

#include <nlohmann/json.hpp>

#include <string>

namespace hocp::detail {

/** Writes every field of the table that applies to `o` at its key (nested: "hocp/g" is
 *  header["hocp"]["g"]). */
void writeTrainingFields(const IhfTrainingOptions& o, nlohmann::json& header);
/** Reads every field of the table; a missing field that is not optional, a value of the
 *  wrong type or out of range, or an unknown choice throws, naming `path` and the key. */
void readTrainingFields(const nlohmann::json& header, IhfTrainingOptions& o, const std::string& path);

} // namespace hocp::detail
