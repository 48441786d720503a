#pragma once
// Benchmark statistics per method and the results files of hocp_bench
// (doc/benchmark.md "Results files"): summary.json, <method>.csv (BOP results format),
// pr_curves.png and summary.md. Every file is written atomically.
#include <hocp/eval/method.h>
#include <hocp/eval/metrics.h>
#include <hocp/eval/targets.h>

#include <map>
#include <string>
#include <vector>

namespace hocp::eval {

/** \brief One method's outcome on one target, with its pose errors (metres). */
struct TargetRecord {
  Target target;         ///< the target and its ground truth
  MethodResult result;   ///< what the method returned
  double diameter = 0;   ///< of the object (metres)
  double error = 0;                  ///< of result.pose; +inf when !result.ok
  std::vector<double> hyp_errors;    ///< one per result.hypotheses
};

/** \brief Benchmark statistics of a set of targets (computeStats()). */
struct Stats {
  int targets = 0;  ///< number of targets
  ///@{
  double recall_010 = 0, recall_008 = 0, f1_008 = 0; ///< recall at 0.10 and 0.08 diameter, best F1 at 0.08
  ///@}
  ///@{
  double ms_median = 0, ms_p90 = 0;  ///< time per target, milliseconds; NaN without targets
  ///@}
  PrCurve pr;                        ///< at 0.08 diameter
};

/** \brief One method's statistics overall and by visibility (summarize()). */
struct MethodSummary {
  std::string name;  ///< the method's name
  Stats all;         ///< over every target
  std::map<std::string, Stats> by_visibility; ///< keys of visibilityBinNames()
  std::map<int, double> train_seconds;        ///< per object
  int failures = 0;                           ///< targets with ok = false
};

/** \brief Statistics of a set of records. The PR curve pools the first `pr_top_k`
 *  hypotheses of each target (1 = the returned pose only). */
Stats computeStats(const std::vector<TargetRecord>& records, int pr_top_k = 1);
/** \brief computeStats() over all records and per visibility bin, with the failures. */
MethodSummary summarize(const std::string& name, const std::vector<TargetRecord>& records,
                        int pr_top_k = 1);

/** \brief BOP results CSV: scene_id,im_id,obj_id,score,R,t,time (R row-major, t in mm,
 *  time in s); one line per target with a pose. */
void writeBopCsv(const std::string& path, const std::vector<TargetRecord>& records);
/** \brief summary.json with exactly the keys of benchmark.md. */
void writeSummaryJson(const std::string& path, const std::string& dataset, int num_targets,
                      const std::vector<MethodSummary>& methods);
/** \brief The table a person reads, plus training times and failures. */
void writeSummaryMarkdown(const std::string& path, const std::string& dataset,
                          int num_targets, const std::vector<MethodSummary>& methods);
/** \brief PR curves (at 0.08 diameter) of every method, drawn with OpenCV. */
void writePrCurvesPng(const std::string& path, const std::vector<MethodSummary>& methods);

} // namespace hocp::eval
