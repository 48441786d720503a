#pragma once
// Small helpers shared by the command-line apps: argument parsing with clear errors.
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace hocp::cli {

/** \brief --key value and --flag arguments; unknown keys are an error. */
class Args {
public:
  Args(int argc, char** argv, const std::set<std::string>& keys, const std::set<std::string>& flags)
  {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (flags.count(a))
        flags_.insert(a);
      else if (keys.count(a)) {
        if (i + 1 >= argc)
          throw std::invalid_argument(a + " needs a value");
        values_[a] = argv[++i];
      }
      else
        throw std::invalid_argument("unknown argument '" + a + "'");
    }
  }
  bool has(const std::string& k) const { return values_.count(k) || flags_.count(k); }
  std::string str(const std::string& k, const std::string& def = {}) const
  {
    auto it = values_.find(k);
    return it == values_.end() ? def : it->second;
  }
  std::string required(const std::string& k) const
  {
    if (!values_.count(k))
      throw std::invalid_argument(k + " is required");
    return values_.at(k);
  }
  double num(const std::string& k, double def) const
  {
    if (!values_.count(k))
      return def;
    return parseNumber(k, values_.at(k));
  }
  std::vector<double> list(const std::string& k, const std::vector<double>& def) const
  {
    if (!values_.count(k))
      return def;
    std::vector<double> out;
    std::stringstream ss(values_.at(k));
    for (std::string item; std::getline(ss, item, ',');)
      out.push_back(parseNumber(k, item));
    if (out.empty())
      throw std::invalid_argument(k + " needs a comma-separated list of numbers");
    return out;
  }

  /** \brief The non-empty items of a comma-separated list ("a,,b" gives a, b). */
  static std::vector<std::string> splitList(const std::string& s)
  {
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, ',');)
      if (!item.empty())
        out.push_back(item);
    return out;
  }

  static double parseNumber(const std::string& key, const std::string& s)
  {
    try {
      std::size_t pos = 0;
      const double v = std::stod(s, &pos);
      if (pos != s.size())
        throw std::invalid_argument(s);
      return v;
    }
    catch (const std::exception&) {
      throw std::invalid_argument(key + ": '" + s + "' is not a number");
    }
  }

private:
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_;
};

} // namespace hocp::cli
