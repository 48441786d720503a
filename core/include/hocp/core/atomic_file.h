#pragma once
// Files are written under a temporary name in the same folder and renamed into place,
// so an interrupted run never leaves a half-written file under the real name and never
// destroys the file the user had.
#include <functional>
#include <string>

namespace hocp {

/** \brief Calls write(tmp_path) and, if it returns without throwing, renames tmp_path to
 *  path. On failure the temporary file is removed and the exception propagates.
 *  \throws hocp::Error if the rename fails. */
void writeFileAtomically(const std::string& path, const std::function<void(const std::string& tmp_path)>& write);

/** \brief writeFileAtomically for a text or binary blob. */
void writeStringAtomically(const std::string& path, const std::string& content);

} // namespace hocp
