#include <hocp/eval/progress.h>

#include <hocp/core/camera.h> // hocp::Error

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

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

std::string progressLogPath(const std::string& out)
{
  return (std::filesystem::path(out) / ".hocp_bench.partial" / "progress.jsonl").string();
}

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

std::string progressSessionLine(const ProgressSession& session)
{
  nlohmann::ordered_json j;
  j["session_start"] = session.session;
  j["build"] = session.build;
  j["jobs"] = session.jobs;
  return j.dump();
}

Progress readProgress(const std::string& path, const RunInfo& run)
{
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error("cannot read the progress log '" + path + "'");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  struct Line {
    std::string text;
    std::size_t end; // offset after the line and its newline
  };
  std::vector<Line> lines;
  for (std::size_t begin = 0; begin < text.size();) {
    std::size_t nl = text.find('\n', begin);
    const bool whole = nl != std::string::npos;
    if (!whole)
      nl = text.size();
    if (nl > begin)
      lines.push_back({text.substr(begin, nl - begin), whole ? nl + 1 : nl});
    begin = nl + 1;
  }
  if (lines.empty())
    throw Error("'" + path + "' is empty: not a hocp_bench progress log");

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(lines[0].text);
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
                  value.dump() + " (to start again instead: --overwrite without --resume)");

  Progress out;
  out.whole_bytes = lines[0].end;
  for (std::size_t no = 1; no < lines.size(); ++no) {
    try {
      const nlohmann::json j = nlohmann::json::parse(lines[no].text);
      if (j.contains("session_start")) {
        out.sessions.push_back(
            {j.at("session_start").get<int>(), j.at("build").get<std::string>(), j.at("jobs").get<int>()});
      }
      else {
        ProgressEntry e;
        e.place = j.at("place").get<std::size_t>();
        e.load = j.at("load").get<double>();
        e.elapsed = j.at("elapsed").get<double>();
        e.session = j.at("session").get<int>();
        e.build = j.at("build").get<std::string>();
        for (const auto& r : j.at("records"))
          e.records.push_back(parseRecordJson(r.dump()));
        out.entries.push_back(std::move(e));
      }
      out.whole_bytes = lines[no].end;
    }
    catch (const std::exception& e) {
      if (no + 1 == lines.size())
        break; // cut short by a kill while it was written: that target runs again
      throw Error("'" + path + "' line " + std::to_string(no + 1) + ": not a progress line (" + e.what() + ")");
    }
  }
  return out;
}

} // namespace hocp::eval
