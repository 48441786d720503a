#pragma once
// Benchmark statistics per method and the results files of hocp_bench
// (doc/benchmark.md "Results files"): records.jsonl (every target of every method at full
// precision), run.json, summary.json, <method>.csv (BOP results format), pr_curves.png and
// summary.md. Every file is written atomically, and every figure in them is computed from
// the records, so a run and a merge of its shards write the same files.
#include <hocp/eval/method.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/targets.h>

#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace hocp::eval {

/** \brief One method's outcome on one target, with its pose errors (metres). */
struct TargetRecord {
  std::size_t index = 0;          ///< the target's place in the run's whole target list (all shards)
  Target target;                  ///< the target and its ground truth
  MethodResult result;            ///< what the method returned
  double diameter = 0;            ///< of the object (metres)
  double error = 0;               ///< of result.pose; +inf when !result.ok
  std::vector<double> hyp_errors; ///< one per result.hypotheses
};

/** \brief Benchmark statistics of a set of targets (computeStats()). */
struct Stats {
  int targets = 0; ///< number of targets
  ///@{
  double recall_010 = 0, recall_008 = 0, f1_008 = 0; ///< recall at 0.10 and 0.08 diameter, best F1 at 0.08
  ///@}
  ///@{
  double ms_median = 0, ms_p90 = 0; ///< time per target, milliseconds; NaN without targets
  ///@}
  PrCurve pr; ///< at 0.08 diameter
};

/** \brief One method's statistics overall and by visibility (summarize()). */
struct MethodSummary {
  std::string name;                           ///< the method's name
  Stats all;                                  ///< over every target
  std::map<std::string, Stats> by_visibility; ///< keys of visibilityBinNames()
  std::map<int, double> train_seconds;        ///< per object
  int failures = 0;                           ///< targets with ok = false
  /** Median over the targets both ran of this method's time divided by the reference
   *  method's (RunInfo::time_reference); NaN without a reference. */
  double time_ratio_median = std::numeric_limits<double>::quiet_NaN();
};

/** \brief How a run was made: what run.json holds and summary.json repeats. */
struct RunInfo {
  std::string dataset;              ///< the dataset folder
  std::string command;              ///< the command line
  std::string selection;            ///< what chose the targets (frames, objects, depth range, seed...)
  std::vector<std::string> methods; ///< in the order given
  std::size_t targets_total = 0;    ///< targets of the whole run (every shard)
  std::string targets_hash;         ///< targetsHash() of the whole target list
  ///@{
  int shard_index = 0, shard_count = 1; ///< this part of the targets: index % count == shard_index
  ///@}
  int jobs = 1;               ///< parallel targets
  int pr_top_k = 1;           ///< hypotheses per target in the PR curve
  std::string time_reference; ///< method the time ratios divide by ("" none)
  /** Per method and object: seconds of preparation (training a PPF model, loading a forest).
   *  Methods that share a preparation (pcl-ppf and pcl-ppf+icp) show it once, at the first. */
  std::map<std::string, std::map<int, double>> prepare_seconds;
  double wall_seconds = 0; ///< of the whole run
  int cpus = 0;            ///< std::thread::hardware_concurrency()
  ///@{
  double load_start = 0, load_mean = 0,
         load_max = 0; ///< 1-minute load average: at the start, mean and max at target ends
  ///@}
  std::vector<std::string> merged_from; ///< the shard folders a merge read
  /** The builds of hocp_bench that wrote the records (git describe at build time), each
   *  once: more than one when shards or the sessions of a resumed run came from different
   *  builds. Empty for run.json files older than the field. */
  std::vector<std::string> builds;
  int sessions = 1; ///< processes that estimated the targets: more than 1 after --resume or a merge
};

/** \brief The results of one method over a run's targets, ordered by TargetRecord::index. */
struct MethodRecords {
  std::string name;                  ///< the method's name as given
  std::vector<TargetRecord> records; ///< one per target
};

/** \brief A hash (16 hex digits) of a target list: ids, instances, boxes and ground-truth
 *  poses, so that shards of runs on different data (a dataset rendered again in place)
 *  are not merged. */
std::string targetsHash(const std::vector<Target>& targets);

/** \brief The file name a method's results take (STEM.csv, overlays STEM_scene...): its
 *  name with every '/' (a forests=DIR setting) as '_'. */
std::string resultFileStem(const std::string& method);

/** \brief Writes every results file into `dir` (which exists): records.jsonl, run.json,
 *  summary.json, summary.md, METHOD.csv and pr_curves.png, all computed from `runs`.
 *  \return the methods' summaries it wrote. */
std::vector<MethodSummary> writeResults(const std::string& dir, const RunInfo& info,
                                        const std::vector<MethodRecords>& runs);

/** \brief One line of records.jsonl: the record at full precision (poses as 16 numbers,
 *  errors in metres and diameters, +inf as null). */
std::string recordJson(const std::string& method, const TargetRecord& record);
/** \brief The method and the record of one recordJson() line. \throws std::exception
 *  (nlohmann::json's) when the line is not a record. */
std::pair<std::string, TargetRecord> parseRecordJson(const std::string& line);
/** \brief Reads records.jsonl. \throws hocp::Error naming the file and line of a malformed
 *  record. */
std::vector<MethodRecords> readRecords(const std::string& path);
/** \brief Reads run.json. \throws hocp::Error naming the file and the missing key. */
RunInfo readRunInfo(const std::string& path);

/** \brief The records and run information of one run from its shards' folders (each with
 *  run.json and records.jsonl).
 *  \param dirs the shard folders, in any order
 *  \param methods when not empty, only these methods (in this order) are kept, and the
 *  shards may have run others besides: every shard must have run each of them, and the
 *  time reference must be among them
 *  \throws hocp::Error when they are not shards of one run: different datasets, methods,
 *  target selections or shard counts, a shard missing or given twice, a kept method a
 *  shard did not run, or records that do not cover the run's targets exactly once. */
std::pair<RunInfo, std::vector<MethodRecords>> mergeShards(const std::vector<std::string>& dirs,
                                                           const std::vector<std::string>& methods = {});

/** \brief Statistics of a set of records. The PR curve pools the first `pr_top_k`
 *  hypotheses of each target (1 = the returned pose only). */
Stats computeStats(const std::vector<TargetRecord>& records, int pr_top_k = 1);
/** \brief computeStats() over all records and per visibility bin, with the failures, and
 *  the median time ratio against `reference` (matched by TargetRecord::index) when given. */
MethodSummary summarize(const std::string& name, const std::vector<TargetRecord>& records, int pr_top_k = 1,
                        const std::vector<TargetRecord>* reference = nullptr);

/** \brief BOP results CSV (bop::writeResultsCsv()): one line per target with a pose. */
void writeBopCsv(const std::string& path, const std::vector<TargetRecord>& records);
/** \brief summary.json: the keys of benchmark.md, plus per method failures,
 *  time_ratio_median and prepare_seconds, and the run's information under "run". */
void writeSummaryJson(const std::string& path, const RunInfo& info, int num_targets,
                      const std::vector<MethodSummary>& methods);
/** \brief The table a person reads, plus preparation times, failures and the run's load. */
void writeSummaryMarkdown(const std::string& path, const RunInfo& info, int num_targets,
                          const std::vector<MethodSummary>& methods);
/** \brief PR curves (at 0.08 diameter) of every method, drawn with OpenCV. */
void writePrCurvesPng(const std::string& path, const std::vector<MethodSummary>& methods);

} // namespace hocp::eval
