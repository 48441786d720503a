#include "cli.h"

#include "build_id.h"

#include <boost/program_options.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>

namespace po = boost::program_options;

namespace hocp::cli {

namespace {

enum class Kind { Flag, Text, Number, Integer, Numbers, Words };

const char* const kPositional = "hocp-positional"; // tokens that follow no flag

std::string bare(const std::string& name) { return name.rfind("--", 0) == 0 ? name.substr(2) : name; }

double toNumber(const std::string& flag, const std::string& s) { return parseNumber("--" + flag, s); }

long long toInteger(const std::string& flag, const std::string& s)
{
  std::size_t pos = 0;
  long long v = 0;
  try {
    v = std::stoll(s, &pos);
  }
  catch (const std::exception&) {
    pos = 0;
  }
  if (s.empty() || pos != s.size())
    throw UsageError("--" + flag + ": '" + s + "' is not a whole number");
  return v;
}

/** Lines over `width` broken at spaces; the continuation is indented by two more than the line. */
std::string wrapped(const std::string& text, std::size_t width)
{
  std::ostringstream os;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    const std::size_t indent = line.find_first_not_of(' ') == std::string::npos ? 0 : line.find_first_not_of(' ');
    while (line.size() > width) {
      std::size_t cut = line.rfind(' ', width);
      const bool at_comma = cut == std::string::npos || cut <= indent + 2; // a list such as k=v,k=v
      if (at_comma)
        cut = line.rfind(',', width - 1);
      if (cut == std::string::npos || cut <= indent + 2)
        break;
      os << line.substr(0, at_comma ? cut + 1 : cut) << "\n";
      line = std::string(indent + 2, ' ') + line.substr(cut + 1);
    }
    os << line << "\n";
  }
  return os.str();
}

} // namespace

struct CommandLine::Impl {
  std::string tool, usage, epilogue;
  std::vector<std::unique_ptr<po::options_description>> sections;
  po::options_description hidden;
  std::map<std::string, std::string> renamed; // flag -> why it is refused
  std::map<std::string, Kind> kinds;
  // Parsed values, by kind.
  std::map<std::string, std::string> texts;
  std::map<std::string, std::vector<double>> numbers;
  std::map<std::string, long long> integers;
  std::map<std::string, std::vector<std::string>> words;
  std::vector<std::string> given;

  po::options_description& current()
  {
    if (sections.empty())
      sections.push_back(std::make_unique<po::options_description>("options", 100, 50));
    return *sections.back();
  }

  void declare(const std::string& name, Kind kind, const std::string& value, const std::string& help)
  {
    if (!kinds.emplace(name, kind).second)
      throw std::logic_error("cli: --" + name + " declared twice");
    if (kind == Kind::Flag)
      current().add_options()(name.c_str(), help.c_str());
    else if (kind == Kind::Words)
      current().add_options()(name.c_str(), po::value<std::vector<std::string>>()->multitoken()->value_name(value),
                              help.c_str());
    else
      current().add_options()(name.c_str(), po::value<std::string>()->value_name(value), help.c_str());
  }

  Kind kindOf(const std::string& name, Kind expected) const
  {
    const auto it = kinds.find(name);
    if (it == kinds.end())
      throw std::logic_error("cli: --" + name + " was not declared");
    if (it->second != expected && !(expected == Kind::Text && it->second != Kind::Flag && it->second != Kind::Words))
      throw std::logic_error("cli: --" + name + " read as another type than declared");
    return it->second;
  }
};

CommandLine::CommandLine(std::string tool, std::string usage) : impl_(std::make_unique<Impl>())
{
  impl_->tool = std::move(tool);
  impl_->usage = std::move(usage);
}

CommandLine::~CommandLine() = default;

CommandLine& CommandLine::flag(const std::string& name, const std::string& help)
{
  impl_->declare(name, Kind::Flag, "", help);
  return *this;
}
CommandLine& CommandLine::text(const std::string& name, const std::string& value, const std::string& help)
{
  impl_->declare(name, Kind::Text, value, help);
  return *this;
}
CommandLine& CommandLine::number(const std::string& name, const std::string& value, const std::string& help)
{
  impl_->declare(name, Kind::Number, value, help);
  return *this;
}
CommandLine& CommandLine::integer(const std::string& name, const std::string& value, const std::string& help)
{
  impl_->declare(name, Kind::Integer, value, help);
  return *this;
}
CommandLine& CommandLine::numbers(const std::string& name, const std::string& value, const std::string& help)
{
  impl_->declare(name, Kind::Numbers, value, help);
  return *this;
}
CommandLine& CommandLine::words(const std::string& name, const std::string& value, const std::string& help)
{
  impl_->declare(name, Kind::Words, value, help);
  return *this;
}
CommandLine& CommandLine::renamed(const std::string& name, const std::string& why)
{
  impl_->renamed[name] = why;
  impl_->hidden.add_options()(name.c_str(), po::value<std::vector<std::string>>()->zero_tokens()->multitoken(), "");
  return *this;
}
CommandLine& CommandLine::section(const std::string& title)
{
  impl_->sections.push_back(std::make_unique<po::options_description>(title, 100, 50));
  return *this;
}
CommandLine& CommandLine::epilogue(std::string text)
{
  impl_->epilogue = std::move(text);
  return *this;
}

bool CommandLine::parse(int argc, const char* const* argv)
{
  Impl& m = *impl_;
  po::options_description all;
  for (const auto& s : m.sections)
    all.add(*s);
  all.add(m.hidden);
  all.add_options()("help", "")("version", "")(kPositional, po::value<std::vector<std::string>>());
  po::positional_options_description positional;
  positional.add(kPositional, -1);
  // Long flags only, never guessed from a prefix: "-10,90" is a value, "--over" is unknown.
  const int style = po::command_line_style::allow_long | po::command_line_style::long_allow_adjacent |
                    po::command_line_style::long_allow_next;
  std::vector<std::string> args;
  for (int i = 1; i < argc; ++i)
    args.push_back(std::string(argv[i]) == "-h" ? "--help" : argv[i]);

  po::parsed_options parsed(&all);
  try {
    parsed = po::command_line_parser(args).options(all).positional(positional).style(style).run();
  }
  catch (const po::error& e) {
    throw UsageError(e.what());
  }
  std::map<std::string, int> seen;
  for (const po::option& o : parsed.options) {
    if (o.string_key == kPositional)
      throw UsageError("unexpected argument '" + o.value.front() + "' (flags are --name value)");
    if (o.string_key == "help") {
      std::cout << help();
      return false;
    }
    if (o.string_key == "version") {
      std::cout << m.tool << ": " << apps::buildId() << "\n";
      return false;
    }
    if (m.renamed.count(o.string_key))
      throw UsageError(m.renamed.at(o.string_key));
    if (seen[o.string_key]++)
      throw UsageError("--" + o.string_key + " is given twice");
    m.given.push_back(o.string_key);
    const std::string& name = o.string_key;
    const Kind kind = m.kinds.at(name);
    if (kind == Kind::Flag) {
      if (!o.value.empty())
        throw UsageError("--" + name + " takes no value");
      continue;
    }
    if (o.value.empty() || (kind != Kind::Words && o.value.front().empty()))
      throw UsageError("--" + name + " needs a value");
    const std::string& v = o.value.front();
    switch (kind) {
    case Kind::Text:
      m.texts[name] = v;
      break;
    case Kind::Number:
      m.numbers[name] = {toNumber(name, v)};
      break;
    case Kind::Integer:
      m.integers[name] = toInteger(name, v);
      break;
    case Kind::Numbers: {
      std::vector<double> out;
      for (const auto& item : splitList(v))
        out.push_back(toNumber(name, item));
      if (out.empty())
        throw UsageError("--" + name + " needs comma-separated numbers, got '" + v + "'");
      m.numbers[name] = out;
      break;
    }
    case Kind::Words:
      m.words[name] = o.value;
      break;
    case Kind::Flag:
      break;
    }
    if (kind != Kind::Words)
      m.texts[name] = v; // every valued flag also reads back as given
  }
  return true;
}

bool CommandLine::has(const std::string& name) const
{
  const std::string n = bare(name);
  if (!impl_->kinds.count(n))
    throw std::logic_error("cli: --" + n + " was not declared");
  for (const auto& g : impl_->given)
    if (g == n)
      return true;
  return false;
}

std::string CommandLine::str(const std::string& name, const std::string& fallback) const
{
  const std::string n = bare(name);
  impl_->kindOf(n, Kind::Text);
  const auto it = impl_->texts.find(n);
  return it == impl_->texts.end() ? fallback : it->second;
}

std::string CommandLine::required(const std::string& name) const
{
  if (!has(name))
    throw UsageError("--" + bare(name) + " is required");
  return str(name);
}

double CommandLine::num(const std::string& name, double fallback) const
{
  const std::string n = bare(name);
  if (impl_->kinds.count(n) && impl_->kinds.at(n) == Kind::Integer)
    return double(integer(n, (long long)(fallback)));
  impl_->kindOf(n, Kind::Number);
  const auto it = impl_->numbers.find(n);
  return it == impl_->numbers.end() ? fallback : it->second.front();
}

long long CommandLine::integer(const std::string& name, long long fallback) const
{
  const std::string n = bare(name);
  impl_->kindOf(n, Kind::Integer);
  const auto it = impl_->integers.find(n);
  return it == impl_->integers.end() ? fallback : it->second;
}

std::vector<double> CommandLine::list(const std::string& name, const std::vector<double>& fallback) const
{
  const std::string n = bare(name);
  impl_->kindOf(n, Kind::Numbers);
  const auto it = impl_->numbers.find(n);
  return it == impl_->numbers.end() ? fallback : it->second;
}

std::vector<std::string> CommandLine::wordList(const std::string& name) const
{
  const std::string n = bare(name);
  impl_->kindOf(n, Kind::Words);
  const auto it = impl_->words.find(n);
  return it == impl_->words.end() ? std::vector<std::string>{} : it->second;
}

std::vector<std::string> CommandLine::given() const { return impl_->given; }

std::string CommandLine::help() const
{
  std::ostringstream os;
  os << wrapped(impl_->usage, 100);
  po::options_description general("every tool", 100, 50);
  general.add_options()("help", "this text (also -h)")("version", "the build: version and git describe");
  unsigned width = general.get_option_column_width(); // one column for every section
  for (const auto& s : impl_->sections)
    width = std::max(width, s->get_option_column_width());
  for (const auto& s : impl_->sections) {
    os << "\n";
    s->print(os, width);
  }
  os << "\n";
  general.print(os, width);
  if (!impl_->epilogue.empty())
    os << "\n" << wrapped(impl_->epilogue, 100);
  return os.str();
}

const std::string& CommandLine::tool() const { return impl_->tool; }

double parseNumber(const std::string& what, const std::string& s)
{
  std::size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(s, &pos);
  }
  catch (const std::exception&) {
    pos = 0;
  }
  if (s.empty() || pos != s.size() || !std::isfinite(v))
    throw UsageError(what + ": '" + s + "' is not a number");
  return v;
}

std::vector<std::string> splitList(const std::string& s)
{
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty())
      out.push_back(item);
  return out;
}

int run(const std::string& tool, const std::function<int()>& body)
{
  try {
    return body();
  }
  catch (const std::invalid_argument& e) { // UsageError too
    std::fprintf(stderr, "%s: %s\n(%s --help lists the flags)\n", tool.c_str(), e.what(), tool.c_str());
    return 2;
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", tool.c_str(), e.what());
    return 1;
  }
}

} // namespace hocp::cli
