#pragma once
// The progress log of a hocp_bench run (doc/eval.md "Stopping and resuming"): one line per
// finished target, flushed as the run goes, so that a run that is killed, runs out of its
// Slurm time or fails on one target can continue with --resume instead of starting again.
// The first line names the run (everything that decides its records); a resumed run must
// be the same run, or it is refused.
#include <hocp/eval/report.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace hocp::eval {

/** \brief One finished target of a progress log: every method's record. */
struct ProgressEntry {
  std::size_t place = 0; ///< the target's place among the shard's targets
  double load = 0;       ///< 1-minute load average when it finished
  double elapsed = 0;    ///< seconds since the run's first session started
  int session = 1;       ///< 1 for the first process, 2 after the first --resume, ...
  std::string build;     ///< the build of hocp_bench that estimated it
  std::vector<std::pair<std::string, TargetRecord>> records; ///< per method, in the run's order
};

/** \brief A session's first line in a progress log: a session that finishes no target is
 *  still counted, with its build. */
struct ProgressSession {
  int session = 1;   ///< 1 for the first process, 2 after the first --resume, ...
  std::string build; ///< the build of hocp_bench
  int jobs = 1;      ///< its --jobs
};

/** \brief What a progress log holds. */
struct Progress {
  std::vector<ProgressEntry> entries;    ///< the finished targets
  std::vector<ProgressSession> sessions; ///< the sessions that started
  /** Bytes of the log up to the end of its last whole line: a line cut short by a kill is
   *  cut off there before the log is appended to. */
  std::uintmax_t whole_bytes = 0;
};

/** \brief Where hocp_bench keeps the progress log of a run into `out`
 *  (OUT/.hocp_bench.partial/progress.jsonl, beside the results it has not committed yet). */
std::string progressLogPath(const std::string& out);

/** \brief The first line of a progress log: what decides a run's records (dataset, target
 *  selection and hash, methods, shard, --pr-top-k, --time-reference); not the jobs. */
std::string progressHeader(const RunInfo& run);

/** \brief One finished target's line (no newline). */
std::string progressLine(const ProgressEntry& entry);
/** \brief A session's line (no newline). */
std::string progressSessionLine(const ProgressSession& session);

/** \brief The progress log at `path`, written by the same run as `run` describes. A last
 *  line cut short (a kill while writing it) is dropped; every other line must be whole.
 *  \throws hocp::Error naming the file when it cannot be read, a line is not a progress
 *  line, or its header names another run (saying what differs and how to start again). */
Progress readProgress(const std::string& path, const RunInfo& run);

} // namespace hocp::eval
