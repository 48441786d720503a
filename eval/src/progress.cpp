#include <hocp/eval/progress.h>

#include <hocp/render/camera.h> // hocp::Error

#include <nlohmann/json.hpp>

#include <fstream>

namespace hocp::eval {

namespace {

nlohmann::ordered_json identity(const RunInfo& run)
{
  nlohmann::ordered_json j;
  j["hocp_bench_progress"] = 1;
  j["dataset"] = run.dataset;
  j["selection"] = run.selection;
  j["targets_total"] = run.targets_total;
  j["targets_hash"] = run.targets_hash;
  j["methods"] = run.methods;
  j["shard"] = {run.shard_index, run.shard_count};
  j["pr_top_k"] = run.pr_top_k;
  j["time_reference"] = run.time_reference;
  return j;
}

} // namespace

std::string progressHeader(const RunInfo& run) { return identity(run).dump(); }

std::string progressLine(const ProgressEntry& e)
{
  nlohmann::ordered_json j;
  j["place"] = e.place;
  j["load"] = e.load;
  j["elapsed"] = e.elapsed;
  j["session"] = e.session;
  j["build"] = e.build;
  j["records"] = nlohmann::ordered_json::array();
  for (const auto& [method, record] : e.records)
    j["records"].push_back(nlohmann::ordered_json::parse(recordJson(method, record)));
  return j.dump();
}

std::vector<ProgressEntry> readProgress(const std::string& path, const RunInfo& run)
{
  std::ifstream in(path);
  if (!in)
    throw Error("cannot read the progress log '" + path + "'");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);)
    if (!line.empty())
      lines.push_back(line);
  if (lines.empty())
    throw Error("'" + path + "' is empty: not a hocp_bench progress log");

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(lines[0]);
    if (header.at("hocp_bench_progress").get<int>() != 1)
      throw Error("unknown version");
  }
  catch (const std::exception& e) {
    throw Error("'" + path + "' line 1: not a hocp_bench progress log (" + std::string(e.what()) + ")");
  }
  const nlohmann::json expected = nlohmann::json::parse(progressHeader(run));
  for (const auto& [key, value] : expected.items())
    if (!header.contains(key) || header[key] != value)
      throw Error("'" + path + "' is the progress of another run: its " + key + " is " +
                  (header.contains(key) ? header[key].dump() : std::string("missing")) + ", this run's is " +
                  value.dump());

  std::vector<ProgressEntry> out;
  for (std::size_t no = 1; no < lines.size(); ++no) {
    try {
      const nlohmann::json j = nlohmann::json::parse(lines[no]);
      ProgressEntry e;
      e.place = j.at("place").get<std::size_t>();
      e.load = j.at("load").get<double>();
      e.elapsed = j.at("elapsed").get<double>();
      e.session = j.at("session").get<int>();
      e.build = j.at("build").get<std::string>();
      for (const auto& r : j.at("records"))
        e.records.push_back(parseRecordJson(r.dump()));
      out.push_back(std::move(e));
    }
    catch (const std::exception& e) {
      if (no + 1 == lines.size())
        break; // cut short by a kill while it was written: that target runs again
      throw Error("'" + path + "' line " + std::to_string(no + 1) + ": not a progress entry (" + e.what() + ")");
    }
  }
  return out;
}

} // namespace hocp::eval
