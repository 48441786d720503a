#pragma once
// The fuzz targets' logic, shared by the libFuzzer mains (fuzz_*.cpp, clang) and the
// regression test (test/test_fuzz_regressions.cpp, any compiler).
//
// Each entry takes one input and returns 0. What the code under test promises counts as
// success (hocp::Error for bad files; ok = false from IhfEstimator::estimate). Anything
// else escapes: another exception type propagates out of the entry (libFuzzer reports it
// as a crash, the regression test as a failure), and a broken invariant of a successful
// result calls std::abort() after printing what was wrong. Input layouts: fuzz/README.md.
#include <cstddef>
#include <cstdint>
#include <string>

namespace hocp::fuzz {

/** \brief Forest loader. First byte 'R': the rest is a whole forest file; anything else:
 *  the rest is the payload, wrapped here with a valid magic, version, size and checksum so
 *  that mutations reach the parser behind the checksum. A forest that loads is walked with
 *  two query patches, and loaded again as an .ihf model (hocp::IhfModel::load). */
int fuzzForestLoad(const std::uint8_t* data, std::size_t size);

/** \brief BOP reader. First byte 'm': the rest is models_info.json (readModelsInfo);
 *  otherwise the rest is split at '#' bytes into scene_gt.json, scene_camera.json and (if
 *  a second '#' is present) scene_gt_info.json of a scene folder 000001 (readScene); the
 *  first byte 's' reads with a 640x480 camera, other values with a size derived from it. */
int fuzzBopReader(const std::uint8_t* data, std::size_t size);

/** \brief Depth image / intrinsics path: a parameter block (image size, intrinsics, box,
 *  options), then the depth as raw uint16 millimetres or floats, or a PNG decoded by
 *  hocp::bop::readDepthPng; runs depthToPoints and IhfEstimator::estimate with a tiny
 *  forest trained on the first call (see fuzzDepthInputInit). */
int fuzzDepthInput(const std::uint8_t* data, std::size_t size);

/** \brief Trains the depth target's forest (idempotent; a few seconds under ASan). Called
 *  from LLVMFuzzerInitialize and lazily by fuzzDepthInput. */
void fuzzDepthInputInit();

/** \brief The forest file bytes a fuzzForestLoad input stands for. */
std::string forestFileFromInput(const std::uint8_t* data, std::size_t size);

/** \brief A small valid forest file (for the seed corpus); with_background gives its leaves
 *  foreground probabilities below 1, so it is written as format version 2. */
std::string makeSeedForestFile(bool with_background = false);
/** \brief The payload of a forest file (bytes between the size field and the checksum). */
std::string forestPayload(const std::string& file);

/** \brief The per-process scratch folder for files the targets write (created on first use,
 *  removed at exit). */
const std::string& scratchDir();

} // namespace hocp::fuzz
