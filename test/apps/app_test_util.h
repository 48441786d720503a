#pragma once
// What the app tests share (test_apps, test_dataset_apps, the viewer's test): running a
// built app as a user does, and the damaged copies of a forest every app that loads one is
// fed. Header-only: each test program has its own copy of these few functions.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace hocp::apptest {

/** \brief An app's exit code (-1 if it did not exit normally, e.g. crashed) and output. */
struct AppRun {
  int rc = -1;
  std::string out; ///< stdout and stderr
};

inline std::string quote(const std::string& s) { return "'" + s + "'"; }

/** \brief Runs `exe args...` through the shell (each argument quoted) and collects stdout
 *  and stderr. */
inline AppRun run(const std::string& exe, const std::vector<std::string>& args)
{
  std::string cmd = quote(exe);
  for (const auto& a : args)
    cmd += " " + quote(a);
  cmd += " 2>&1";
  AppRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p)
    return r;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;)
    r.out.append(buf, n);
  const int st = pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

inline std::string readFile(const std::filesystem::path& p)
{
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

/** \brief Writes dir/foreign.ihf (a JSON file), truncated.ihf (the first half of `forest`),
 *  flipped.ihf (one bit flipped in the middle) and future.ihf (format version 2). */
inline void writeDamagedForests(const std::filesystem::path& dir, const std::string& forest)
{
  auto write = [&](const char* name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
  };
  write("foreign.ihf", "{\"forest\": \"no, a JSON file\"}\n");
  write("truncated.ihf", forest.substr(0, forest.size() / 2));
  std::string flipped = forest;
  flipped[flipped.size() / 2] = char(flipped[flipped.size() / 2] ^ 0x01);
  write("flipped.ihf", flipped);
  std::string future = forest;
  future[8] = 99; // the uint32 format version after the 8-byte magic, little-endian: far in the future
  write("future.ihf", future);
}

/** \brief The keep-or-replace contract of an app's output: with `file` holding the user's
 *  bytes, `exe args` is refused (exit code `refused_rc`) with a message naming --overwrite and leaves the file, and
 *  its folder, as they were; with --overwrite appended it succeeds and leaves no temporary file beside `file`.
 *  \return both runs, for the caller's own checks (e.g. of what the second one wrote). */
struct KeptThenReplaced {
  AppRun refused, replaced;
};
inline KeptThenReplaced expectKeptThenReplaced(const std::string& exe, std::vector<std::string> args,
                                               const std::filesystem::path& file, int refused_rc)
{
  const std::string users = "the user's file";
  std::ofstream(file, std::ios::binary) << users;
  auto listing = [&] {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(file.parent_path()))
      names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  };
  const auto before = listing();
  const AppRun refused = run(exe, args);
  EXPECT_EQ(refused.rc, refused_rc) << refused.out;
  EXPECT_NE(refused.out.find("exists (use --overwrite"), std::string::npos) << refused.out;
  EXPECT_EQ(readFile(file), users) << "the refused run changed " << file;
  EXPECT_EQ(listing(), before) << "the refused run added or removed files beside " << file;

  args.push_back("--overwrite");
  const AppRun replaced = run(exe, args);
  EXPECT_EQ(replaced.rc, 0) << replaced.out;
  EXPECT_NE(readFile(file), users) << "--overwrite did not replace " << file;
  for (const auto& e : std::filesystem::directory_iterator(file.parent_path()))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << "temporary file left: " << e.path();
  return {refused, replaced};
}

} // namespace hocp::apptest
