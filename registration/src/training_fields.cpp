// The training options declared once: each field's place in the .ihf header, hocp_train's
// flag, and how its value is read and written as JSON and as text.
#include "training_fields.h"
#include "exact_text.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <type_traits>

namespace hocp {

namespace {

using json = nlohmann::json;

template <typename T>
struct IsChoice : std::is_enum<T> {
};

using detail::exactText;

template <typename T>
T fromText(const std::string& text, const std::string& what)
{
  if constexpr (IsChoice<T>::value) {
    return choiceNamed<T>(text, what);
  }
  else if constexpr (std::is_same_v<T, std::vector<double>>) {
    // Empty items are skipped ("1,2," is 1, 2), as the apps' other lists do.
    std::vector<double> out;
    std::size_t at = 0;
    while (at <= text.size()) {
      const std::size_t end = std::min(text.find(',', at), text.size());
      if (end > at)
        out.push_back(fromText<double>(text.substr(at, end - at), what));
      at = end + 1;
    }
    if (out.empty())
      throw Error(what + ": '" + text + "' has no number");
    return out;
  }
  else {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(v))
      throw Error(what + ": '" + text + "' is not a number");
    if constexpr (std::is_integral_v<T>) {
      // Read again as an integer, exactly (a double loses seeds above 2^53), in T's range.
      const std::string range =
          std::to_string(std::numeric_limits<T>::min()) + ".." + std::to_string(std::numeric_limits<T>::max());
      errno = 0;
      char* iend = nullptr;
      bool ok = text.find_first_not_of("+-0123456789") == std::string::npos;
      T out = 0;
      if constexpr (std::is_unsigned_v<T>) {
        const unsigned long long u = std::strtoull(text.c_str(), &iend, 10);
        ok = ok && text[0] != '-' && u <= std::numeric_limits<T>::max();
        out = T(u);
      }
      else {
        const long long i = std::strtoll(text.c_str(), &iend, 10);
        ok = ok && i >= std::numeric_limits<T>::min() && i <= std::numeric_limits<T>::max();
        out = T(i);
      }
      if (!ok || errno == ERANGE || *iend != '\0')
        throw Error(what + ": '" + text + "' is not a whole number in " + range);
      return out;
    }
    else {
      if (std::abs(v) > double(std::numeric_limits<T>::max()))
        throw Error(what + ": '" + text + "' is out of range");
      return T(v);
    }
  }
}

template <typename T>
std::string toText(const T& v)
{
  if constexpr (IsChoice<T>::value) {
    return choiceName(v);
  }
  else if constexpr (std::is_same_v<T, std::vector<double>>) {
    std::string s;
    for (double x : v)
      s += (s.empty() ? "" : ",") + exactText(x);
    return s;
  }
  else if constexpr (std::is_integral_v<T>) {
    return std::to_string(v);
  }
  else {
    return exactText(double(v));
  }
}

template <typename T>
json toJson(const T& v)
{
  if constexpr (IsChoice<T>::value)
    return choiceName(v);
  else
    return json(v);
}

using Written = bool (*)(const IhfTrainingOptions&);
bool always(const IhfTrainingOptions&) { return true; }
bool withClutter(const IhfTrainingOptions& o) { return o.clutteredViews(); }

// One field: its names, and its value's four conversions, typed once by T.
struct Field {
  TrainingOptionField names;
  bool optional = false; // may be absent from a file (older builds'): the default stays
  Written written = always;
  std::function<json(const IhfTrainingOptions&)> to_json;
  std::function<void(IhfTrainingOptions&, const json&, const std::string& what)> from_json;
  std::function<void(IhfTrainingOptions&, const std::string& text, const std::string& what)> from_text;
  std::function<std::string(const IhfTrainingOptions&)> to_text;
};

template <typename T>
Field field(const char* key, const char* flag, const char* value_name, const char* help, T& (*ref)(IhfTrainingOptions&),
            bool optional = false, Written written = always)
{
  Field f;
  std::string shown = value_name ? value_name : "";
  if constexpr (IsChoice<T>::value)
    shown = choiceNames<T>("|");
  f.names = {key, flag ? flag : "", shown, help ? help : ""};
  f.optional = optional;
  f.written = written;
  // ref() only reads through the const overloads' cast: no field is written by them.
  f.to_json = [ref](const IhfTrainingOptions& o) { return toJson(ref(const_cast<IhfTrainingOptions&>(o))); };
  f.from_json = [ref](IhfTrainingOptions& o, const json& v, const std::string& what) {
    ref(o) = detail::headerValue<T>(v, what);
  };
  f.from_text = [ref](IhfTrainingOptions& o, const std::string& text, const std::string& what) {
    ref(o) = fromText<T>(text, what);
  };
  f.to_text = [ref](const IhfTrainingOptions& o) { return toText(ref(const_cast<IhfTrainingOptions&>(o))); };
  return f;
}

// Every training option the header records as a plain value. What is composed of several
// values or stored otherwise (the view cone, max_abs_weight's "none", the occluders'
// names) is written and read by model_io.cpp; the flags made of several fields
// (--elevation, --view-cone) by hocp_train.
const std::vector<Field>& fields()
{
  using O = IhfTrainingOptions;
  static const std::vector<Field> table = {
      field<int>("views/level", "level", "L", "view-sphere subdivisions 0..3 (2: 162 directions)",
                 [](O& o) -> int& { return o.views.level; }),
      field<double>("views/min_elevation_deg", nullptr, nullptr, nullptr,
                    [](O& o) -> double& { return o.views.min_elevation_deg; }),
      field<double>("views/max_elevation_deg", nullptr, nullptr, nullptr,
                    [](O& o) -> double& { return o.views.max_elevation_deg; }),
      field<std::vector<double>>("views/rolls_deg", "rolls", "A,B,...", "in-plane rotations, degrees",
                                 [](O& o) -> std::vector<double>& { return o.views.rolls_deg; }),
      field<std::vector<double>>("views/radii_m", "radii", "R,...", "camera distances in metres",
                                 [](O& o) -> std::vector<double>& { return o.views.radii; }),
      field<double>("camera/fx", nullptr, nullptr, nullptr, [](O& o) -> double& { return o.camera.fx; }),
      field<double>("camera/fy", nullptr, nullptr, nullptr, [](O& o) -> double& { return o.camera.fy; }),
      field<double>("camera/cx", nullptr, nullptr, nullptr, [](O& o) -> double& { return o.camera.cx; }),
      field<double>("camera/cy", nullptr, nullptr, nullptr, [](O& o) -> double& { return o.camera.cy; }),
      field<int>("camera/width", nullptr, nullptr, nullptr, [](O& o) -> int& { return o.camera.width; }),
      field<int>("camera/height", nullptr, nullptr, nullptr, [](O& o) -> int& { return o.camera.height; }),
      field<double>("camera/pixel_center", nullptr, nullptr, nullptr,
                    [](O& o) -> double& { return o.camera.pixel_center; }),
      field<std::vector<double>>("scales", "scales", "S,...", "scale-space factors s_i",
                                 [](O& o) -> std::vector<double>& { return o.scales; }),
      field<int>("patches_per_view", "patches", "N", "patches per view and scale",
                 [](O& o) -> int& { return o.patches_per_view; }),
      field<int>("N", "N", "N", "IBS resolution", [](O& o) -> int& { return o.N; }),
      field<double>("hocp/g", "g", "G", "patch size", [](O& o) -> double& { return o.hocp.g; }),
      field<int>("hocp/d", "d", "D", "HoCP size: 128, 256 or 512", [](O& o) -> int& { return o.hocp.d; }),
      field<WindowMode>("hocp/window", "window", nullptr, "patch window (fixed: w = g N; paper: g N max(ext))",
                        [](O& o) -> WindowMode& { return o.hocp.window; }),
      field<DepthRange>("hocp/depth_range", "depth-range", nullptr,
                        "members kept along depth (cube: |dz| <= w / 2; column: the whole column)",
                        [](O& o) -> DepthRange& { return o.hocp.depth_range; }),
      field<RMaxMode>("hocp/r_max", "r-max", nullptr,
                      "outer shell radius (fixed: w / sqrt 2; farthest: each patch's farthest member, the paper's)",
                      [](O& o) -> RMaxMode& { return o.hocp.r_max; }),
      field<HistogramWeighting>("hocp/weighting", nullptr, nullptr, nullptr,
                                [](O& o) -> HistogramWeighting& { return o.hocp.weighting; }),
      field<WeightSolver>(
          "hocp/solver", "solver", nullptr, "weight solver when weights are needed",
          [](O& o) -> WeightSolver& { return o.hocp.solver; }, true),
      field<int>("grid", nullptr, nullptr, nullptr, [](O& o) -> int& { return o.grid; }),
      field<int>("forest/trees", "trees", "T", "trees", [](O& o) -> int& { return o.forest.trees; }),
      field<int>("forest/max_depth", "tree-depth", "D", "maximum tree depth",
                 [](O& o) -> int& { return o.forest.max_depth; }),
      field<int>("forest/min_leaf", "min-leaf", "M", "a node with at most M samples is a leaf",
                 [](O& o) -> int& { return o.forest.min_leaf; }),
      field<double>("forest/subset_fraction", nullptr, nullptr, nullptr,
                    [](O& o) -> double& { return o.forest.subset_fraction; }),
      field<int>("forest/templates", "templates", "K", "template patches tried per split",
                 [](O& o) -> int& { return o.forest.templates; }),
      field<int>("forest/thresholds", "thresholds", "T", "thresholds tried per template",
                 [](O& o) -> int& { return o.forest.thresholds; }),
      field<int>("forest/max_split_samples", nullptr, nullptr, nullptr,
                 [](O& o) -> int& { return o.forest.max_split_samples; }),
      field<float>("forest/depth_eps_cells", nullptr, nullptr, nullptr,
                   [](O& o) -> float& { return o.forest.depth_eps_cells; }),
      field<std::uint64_t>("forest/seed", nullptr, nullptr, nullptr,
                           [](O& o) -> std::uint64_t& { return o.forest.seed; }),
      field<double>(
          "forest/class_split_probability", "class-split", "P", "chance a node with both classes splits by class",
          [](O& o) -> double& { return o.forest.class_split_probability; }, true, withClutter),
      field<std::uint64_t>("seed", "seed", "S", "patch sampling and forest seed (same seed = same forest)",
                           [](O& o) -> std::uint64_t& { return o.seed; }),
      field<double>(
          "clutter/occlusion", "occlusion", "F",
          "also train on a cluttered copy of every view: on a table, beside solids, an occluder "
          "hiding up to F (0..0.95) of the silhouette, Kinect noise, cropped by a coarse box "
          "(0: the object alone)",
          [](O& o) -> double& { return o.occlusion; }, true, withClutter),
      field<int>(
          "clutter/background_patches", "background-patches", "N",
          "patches on clutter per cluttered view and scale, labelled background: the forest "
          "learns a foreground probability",
          [](O& o) -> int& { return o.background_patches; }, true, withClutter),
      field<std::vector<double>>(
          "clutter/scales", "clutter-scales", "S,...", "scales the cluttered copies are normalised at",
          [](O& o) -> std::vector<double>& { return o.clutter_scales; }, true, withClutter),
  };
  return table;
}

const Field& fieldOf(const std::string& key)
{
  std::string keys;
  for (const Field& f : fields()) {
    if (key == f.names.key)
      return f;
    keys += (keys.empty() ? "" : ", ") + f.names.key;
  }
  throw Error("no training option '" + key + "' (the options: " + keys + ")");
}

json::json_pointer pointerOf(const std::string& key) { return json::json_pointer("/" + key); }

} // namespace

const std::vector<TrainingOptionField>& trainingOptionFields()
{
  static const std::vector<TrainingOptionField> names = [] {
    std::vector<TrainingOptionField> out;
    for (const Field& f : fields())
      out.push_back(f.names);
    return out;
  }();
  return names;
}

void setTrainingOption(IhfTrainingOptions& o, const std::string& key, const std::string& value, const std::string& what)
{
  fieldOf(key).from_text(o, value, what.empty() ? "training option " + key : what);
}

std::string trainingOptionText(const IhfTrainingOptions& o, const std::string& key) { return fieldOf(key).to_text(o); }

namespace detail {

void writeTrainingFields(const IhfTrainingOptions& o, nlohmann::json& header)
{
  for (const Field& f : fields())
    if (f.written(o))
      header[pointerOf(f.names.key)] = f.to_json(o);
}

void readTrainingFields(const nlohmann::json& header, IhfTrainingOptions& o, const std::string& path)
{
  for (const Field& f : fields()) {
    const std::string what = "forest file '" + path + "': header field '" + f.names.key + "'";
    const json::json_pointer at = pointerOf(f.names.key);
    bool present = false;
    try {
      present = header.contains(at);
    }
    catch (const json::exception&) { // a parent that is not an object
      throw Error(what + ": its parent has the wrong type");
    }
    if (!present) {
      if (f.optional)
        continue;
      throw Error("forest file '" + path + "': header has no '" + f.names.key + "'");
    }
    f.from_json(o, header.at(at), what);
  }
}

} // namespace detail
} // namespace hocp
