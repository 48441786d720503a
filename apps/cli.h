#pragma once
// The command line of every app, one parser (Boost.Program_options behind a small class):
// typed values checked before any work, `--name value` and `--name=value`, unknown or
// repeated flags refused by name, and a --help generated from the declarations so that it
// lists exactly the flags the tool takes. Every tool also answers --version.
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace hocp::cli {

/** \brief A command line the tool cannot run with (exit status 2): an unknown flag, a
 *  missing or malformed value, flags that do not go together. */
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/** \brief The tool's flags, declared once: the parser, the accessors and --help use them.
 *  Names are given without the dashes ("forest"); accessors take either form. */
class CommandLine {
public:
  /** \param usage the "usage: ..." lines and what the tool is for, printed above the flags. */
  CommandLine(std::string tool, std::string usage);
  ~CommandLine();
  CommandLine(const CommandLine&) = delete;
  CommandLine& operator=(const CommandLine&) = delete;

  // Declarations. `value` names the value in --help ("F.ihf", "N", "x,y,w,h").
  CommandLine& flag(const std::string& name, const std::string& help);
  CommandLine& text(const std::string& name, const std::string& value, const std::string& help);
  CommandLine& number(const std::string& name, const std::string& value, const std::string& help);
  CommandLine& integer(const std::string& name, const std::string& value, const std::string& help);
  /** Comma-separated numbers ("-10,90"); each item must be a number. */
  CommandLine& numbers(const std::string& name, const std::string& value, const std::string& help);
  /** Several words after the flag, up to the next flag (--merge OUT DIR DIR). */
  CommandLine& words(const std::string& name, const std::string& value, const std::string& help);
  /** A flag the tool refuses with `why` (a flag that was renamed); not in --help. */
  CommandLine& renamed(const std::string& name, const std::string& why);
  /** A heading in --help before the flags declared next. */
  CommandLine& section(const std::string& title);
  /** Text printed after the flags (method names, option keys). */
  CommandLine& epilogue(std::string text);

  /** \brief Reads argv. \return false when --help or --version was answered (exit 0).
   *  \throws UsageError naming the flag and what is wrong. */
  bool parse(int argc, const char* const* argv);

  bool has(const std::string& name) const;
  std::string str(const std::string& name, const std::string& fallback = {}) const;
  /** \throws UsageError "--name is required" when it was not given. */
  std::string required(const std::string& name) const;
  double num(const std::string& name, double fallback) const;
  long long integer(const std::string& name, long long fallback) const;
  std::vector<double> list(const std::string& name, const std::vector<double>& fallback) const;
  std::vector<std::string> wordList(const std::string& name) const;
  /** The flags given, in order, without dashes (for rules such as "--merge takes only ..."). */
  std::vector<std::string> given() const;

  std::string help() const;
  const std::string& tool() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/** \brief A finite number, all of `s`. \throws UsageError "what: 's' is not a number". */
double parseNumber(const std::string& what, const std::string& s);

/** \brief The non-empty items of a comma-separated list ("a,,b" gives a, b). */
std::vector<std::string> splitList(const std::string& s);

/** \brief Runs a tool's body with the apps' exit statuses: 0 done, 1 an error while
 *  working (printed as "tool: message"), 2 a UsageError or std::invalid_argument (printed
 *  with a pointer to --help). */
int run(const std::string& tool, const std::function<int()>& body);

} // namespace hocp::cli
