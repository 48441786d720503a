#pragma once
// Versioned binary forest files.
//
// Layout (little endian): magic "HOCPIHF\0" (8 bytes), u32 format version, u64 payload
// size, payload, u64 FNV-1a checksum of the payload (kForestFormatVersion says what each
// version adds). The payload starts with a JSON
// header (u32 length + text: the training configuration, the model's name, diameter and
// centre, the descriptor settings), then an opaque blob (u32 length + bytes: the caller's,
// e.g. the model mesh), then the templates and the trees. The loader
// checks the magic, the version, every size against the bytes that remain (a header that
// claims billions of nodes is refused before anything is allocated), every index, and the
// checksum, and names the file, the offset and what was wrong.
#include <hocp/ml/hough_forest.h>

#include <string>

namespace hocp::ml {

/** \brief The newest format version: loadForest() reads it and every older one, and
 *  refuses a newer one by its number. Version 2 adds each leaf's foreground probability
 *  (a forest trained with background patches); saveForest() writes version 1 for a forest
 *  without them, so that builds from before version 2 still read it. */
constexpr std::uint32_t kForestFormatVersion = 2;

/** \brief Writes forest + header (any JSON object as text) + blob atomically. */
void saveForest(const std::string& path, const HoughForest& forest, const std::string& header_json,
                const std::string& blob = {});

/** \brief Loads a forest; returns the header JSON text, and the blob if asked.
 *  \throws hocp::Error */
std::string loadForest(const std::string& path, HoughForest& forest, std::string* blob = nullptr);

/** \brief The file bytes around a payload: magic, version, payload size, payload and
 *  its checksum (what saveForest writes; the fuzzer frames mutated payloads with it so
 *  that they reach the payload checks). */
std::string frameForestPayload(const std::string& payload, std::uint32_t version);

/** \brief The same from bytes in memory (the fuzzer's entry point); `name` is used in
 *  error messages. */
std::string loadForestFromBytes(const std::string& bytes, const std::string& name, HoughForest& forest,
                                std::string* blob = nullptr);

} // namespace hocp::ml
