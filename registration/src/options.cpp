#include <hocp/registration/ihf_options.h>

#include "exact_text.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace hocp {

namespace {
double number(const std::string& key, const std::string& value)
{
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || !std::isfinite(v))
    throw Error("IHF option " + key + ": '" + value + "' is not a number");
  return v;
}
int integer(const std::string& key, const std::string& value)
{
  const double v = number(key, value);
  if (v != double(int(v)))
    throw Error("IHF option " + key + ": '" + value + "' is not an integer");
  return int(v);
}
bool flag(const std::string& key, const std::string& value)
{
  if (value == "1" || value == "true" || value == "on")
    return true;
  if (value == "0" || value == "false" || value == "off")
    return false;
  throw Error("IHF option " + key + ": '" + value + "' is not 0/1");
}

using detail::exactText;

// Every option settable by name, declared once: its key, how it is read from text and how
// it is written back. setIhfOption(), ihfOptionKeys() and ihfOptionsString() all read this.
struct Field {
  const char* key;
  void (*set)(IhfOptions&, const std::string& key, const std::string& value);
  std::string (*get)(const IhfOptions&);
};

template <double IhfOptions::*M>
Field numberField(const char* key)
{
  return {key, [](IhfOptions& o, const std::string& k, const std::string& v) { o.*M = number(k, v); },
          [](const IhfOptions& o) { return exactText(o.*M); }};
}
template <int IhfOptions::*M>
Field integerField(const char* key)
{
  return {key, [](IhfOptions& o, const std::string& k, const std::string& v) { o.*M = integer(k, v); },
          [](const IhfOptions& o) { return std::to_string(o.*M); }};
}
template <bool IhfOptions::*M>
Field flagField(const char* key)
{
  return {key, [](IhfOptions& o, const std::string& k, const std::string& v) { o.*M = flag(k, v); },
          [](const IhfOptions& o) { return std::string(o.*M ? "1" : "0"); }};
}

const std::vector<Field>& fields()
{
  static const std::vector<Field> table = {
      integerField<&IhfOptions::iterations>("iterations"),
      numberField<&IhfOptions::iterate_below>("iterate_below"),
      numberField<&IhfOptions::psi1>("psi1"),
      numberField<&IhfOptions::psi2>("psi2"),
      {"removal",
       [](IhfOptions& o, const std::string&, const std::string& v) {
         if (v == "cumulative")
           o.removal = ClutterRemoval::Cumulative;
         else if (v == "fresh")
           o.removal = ClutterRemoval::Fresh;
         else
           throw Error("IHF option removal: '" + v + "' is not cumulative or fresh");
       },
       [](const IhfOptions& o) { return std::string(o.removal == ClutterRemoval::Fresh ? "fresh" : "cumulative"); }},
      flagField<&IhfOptions::silhouette_mask>("silhouette_mask"),
      integerField<&IhfOptions::silhouette_dilation>("silhouette_dilation"),
      flagField<&IhfOptions::output_best>("output_best"),
      integerField<&IhfOptions::stride>("stride"),
      flagField<&IhfOptions::depth_gate>("depth_gate"),
      flagField<&IhfOptions::ray_correction>("ray_correction"),
      numberField<&IhfOptions::translation_sigma>("translation_sigma"),
      numberField<&IhfOptions::rotation_sigma_deg>("rotation_sigma_deg"),
      integerField<&IhfOptions::top_k>("top_k"),
      flagField<&IhfOptions::verify>("verify"),
      integerField<&IhfOptions::verify_rotations>("verify_rotations"),
      numberField<&IhfOptions::verify_tolerance>("verify_tolerance"),
      integerField<&IhfOptions::pool_rotations>("pool_rotations"),
      integerField<&IhfOptions::depth_seeds>("depth_seeds"),
      numberField<&IhfOptions::seed_step>("seed_step"),
      integerField<&IhfOptions::seed_hypotheses>("seed_hypotheses"),
      numberField<&IhfOptions::seed_below>("seed_below"),
      numberField<&IhfOptions::foreground_mask>("foreground_mask"),
      numberField<&IhfOptions::converge_fraction>("converge_fraction"),
      integerField<&IhfOptions::threads>("threads"),
      // The solver: the .ihf header's names (hocp/features/hocp.h), or "trained".
      {"solver",
       [](IhfOptions& o, const std::string&, const std::string& v) {
         if (v == "trained")
           o.solver.reset();
         else
           o.solver = choiceNamed<WeightSolver>(v, "IHF option solver");
       },
       [](const IhfOptions& o) { return std::string(o.solver ? choiceName(*o.solver) : "trained"); }},
  };
  return table;
}

} // namespace

std::vector<std::string> ihfOptionKeys()
{
  std::vector<std::string> keys;
  for (const Field& f : fields())
    keys.push_back(f.key);
  return keys;
}

void setIhfOption(IhfOptions& o, const std::string& key, const std::string& value)
{
  for (const Field& f : fields())
    if (key == f.key)
      return f.set(o, key, value);
  std::string known;
  for (const Field& f : fields())
    known += (known.empty() ? "" : ", ") + std::string(f.key);
  throw Error("unknown IHF option '" + key + "' (" + known + ")");
}

std::string ihfOptionsString(const IhfOptions& o)
{
  std::string out;
  for (const Field& f : fields())
    out += (out.empty() ? "" : ",") + std::string(f.key) + "=" + f.get(o);
  return out;
}

void refuseHeldBackIterations(const IhfOptions& o, const std::string& who)
{
  if (o.iterate_below > 0)
    throw Error("iterate_below = " + std::to_string(o.iterate_below) +
                " holds the iterations back until a refined pool scores low, and " + who +
                " does not refine the pool (ihf+refine and pcl::IterativeHoughForestRegistration do)");
}

void IhfOptions::validate() const
{
  auto refuse = [](const std::string& what) { throw Error("IHF options: " + what); };
  auto num = [](double v) { return std::to_string(v); };
  if (iterations < 0)
    refuse("iterations = " + std::to_string(iterations) + " must be >= 0");
  if (!(psi1 > 0) || !(psi2 >= psi1) || !std::isfinite(psi2))
    refuse("psi1 = " + num(psi1) + ", psi2 = " + num(psi2) + " must have 0 < psi1 <= psi2");
  if (stride < 1)
    refuse("stride = " + std::to_string(stride) + " must be >= 1");
  if (!(translation_sigma > 0) || !std::isfinite(translation_sigma))
    refuse("translation_sigma = " + num(translation_sigma) + " must be > 0");
  if (!(rotation_sigma_deg > 0) || !std::isfinite(rotation_sigma_deg))
    refuse("rotation_sigma_deg = " + num(rotation_sigma_deg) + " must be > 0");
  if (verify && (!(verify_tolerance > 0) || !std::isfinite(verify_tolerance)))
    refuse("verify_tolerance = " + num(verify_tolerance) + " must be > 0 with verify on");
  if (!(foreground_mask >= 0 && foreground_mask <= 1))
    refuse("foreground_mask = " + num(foreground_mask) + " must be a probability in [0, 1]");
  if (!(converge_fraction >= 0)) // (1 and above: any change counts as settled)
    refuse("converge_fraction = " + num(converge_fraction) + " must be >= 0");
  if (depth_seeds < 0 || depth_seeds > 16)
    refuse("depth_seeds = " + std::to_string(depth_seeds) + " must be 0 (off) .. 16");
  if (depth_seeds > 0 && (!(seed_step > 0) || !std::isfinite(seed_step)))
    refuse("seed_step = " + num(seed_step) + " must be > 0 with depth seeds on");
  if (!(iterate_below >= 0 && iterate_below <= 1))
    refuse("iterate_below = " + num(iterate_below) + " must be a score in [0, 1] (0: always iterate)");
  if (!(seed_below >= 0 && seed_below <= 1))
    refuse("seed_below = " + num(seed_below) + " must be a score in [0, 1] (0: always seed)");
  if (seed_hypotheses < 1)
    refuse("seed_hypotheses = " + std::to_string(seed_hypotheses) + " must be >= 1");
  if (threads < 0 || threads > 256)
    refuse("threads = " + std::to_string(threads) + " must be 0 (every core) .. 256");
}

void setIhfOptions(IhfOptions& o, const std::string& list)
{
  std::size_t begin = 0;
  while (begin < list.size()) {
    std::size_t end = list.find(',', begin);
    if (end == std::string::npos)
      end = list.size();
    const std::string item = list.substr(begin, end - begin);
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Error("IHF option '" + item + "' is not key=value");
    setIhfOption(o, item.substr(0, eq), item.substr(eq + 1));
    begin = end + 1;
  }
  o.validate();
}

} // namespace hocp
