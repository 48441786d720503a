#pragma once
// The build of the apps, for the files they write (hocp_bench's run.json): shards or
// sessions of a run that came from different builds say so. Defined in a source that
// cmake/HoCPBuildId.cmake writes at every build.
namespace hocp::apps {
/** "HoCP 0.1.0 (72ea8d9c1b2a-dirty)": the version and git describe of the tree built. */
const char* buildId();
} // namespace hocp::apps
