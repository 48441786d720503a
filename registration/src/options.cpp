#include <hocp/registration/ihf_options.h>

#include <cmath>
#include <cstdlib>
#include <string>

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
} // namespace

void setIhfOption(IhfOptions& o, const std::string& key, const std::string& value)
{
  if (key == "iterations")
    o.iterations = integer(key, value);
  else if (key == "psi1")
    o.psi1 = number(key, value);
  else if (key == "psi2")
    o.psi2 = number(key, value);
  else if (key == "removal") {
    if (value == "cumulative")
      o.removal = ClutterRemoval::Cumulative;
    else if (value == "fresh")
      o.removal = ClutterRemoval::Fresh;
    else
      throw Error("IHF option removal: '" + value + "' is not cumulative or fresh");
  }
  else if (key == "silhouette_mask")
    o.silhouette_mask = flag(key, value);
  else if (key == "silhouette_dilation")
    o.silhouette_dilation = integer(key, value);
  else if (key == "output_best")
    o.output_best = flag(key, value);
  else if (key == "stride")
    o.stride = integer(key, value);
  else if (key == "depth_gate")
    o.depth_gate = flag(key, value);
  else if (key == "ray_correction")
    o.ray_correction = flag(key, value);
  else if (key == "translation_sigma")
    o.translation_sigma = number(key, value);
  else if (key == "rotation_sigma_deg")
    o.rotation_sigma_deg = number(key, value);
  else if (key == "top_k")
    o.top_k = integer(key, value);
  else if (key == "verify")
    o.verify = flag(key, value);
  else if (key == "verify_rotations")
    o.verify_rotations = integer(key, value);
  else if (key == "pool_rotations")
    o.pool_rotations = integer(key, value);
  else if (key == "verify_tolerance")
    o.verify_tolerance = number(key, value);
  else if (key == "foreground_mask")
    o.foreground_mask = number(key, value);
  else if (key == "converge_fraction")
    o.converge_fraction = number(key, value);
  else if (key == "threads")
    o.threads = integer(key, value);
  else if (key == "solver") {
    if (value == "trained")
      o.solver.reset();
    else if (value == "fast" || value == "exact")
      o.solver = value == "exact" ? WeightSolver::LeastSquares : WeightSolver::Multilevel;
    else
      throw Error("IHF option solver: '" + value + "' is not trained, fast or exact");
  }
  else
    throw Error("unknown IHF option '" + key +
                "' (iterations, psi1, psi2, removal, silhouette_mask, silhouette_dilation, output_best, "
                "stride, depth_gate, ray_correction, translation_sigma, rotation_sigma_deg, top_k, verify, verify_rotations, "
                "verify_tolerance, pool_rotations, foreground_mask, converge_fraction, threads, solver)");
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
