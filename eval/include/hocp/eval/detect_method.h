#pragma once
// The detector (hocp/detection, issue 19) as a benchmark method, "detect": it searches the
// whole depth image for the target's object and returns its best instance, as BOP's
// localization task asks (the object given, no box). hocp_bench --task localization runs it
// beside the whole-scene PPF baselines (doc/eval.md).
#include <hocp/eval/ihf_methods.h>

#include <memory>

namespace hocp::eval {

/** \brief Registers "detect" in the method registry: per target, a hocp::Detector over the
 *  object's forest alone (DetectorOptions' defaults, every instance kept whatever its
 *  confidence) searches the whole image, box ignored; the best instance is the pose, its
 *  confidence (the score: no calibration) the score. Settings in the name: forests=DIR, and
 *  any key of hocp::setIhfOption for the forest's inference per proposal ("detect:stride=8").
 *  \throws hocp::Error naming a bad option (when the method is made). */
void registerDetectMethod(std::shared_ptr<ForestSource> forests);

} // namespace hocp::eval
