// .ihf files: the ml forest format with a JSON header describing the training and the
// object, and the mesh (or the point-cloud model's points) as the blob.
#include <hocp/ml/forest_io.h>
#include <hocp/registration/ihf_model.h>

#include "patches_to_store.h"
#include "training_fields.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <initializer_list>
#include <cstdint>
#include <cstring>

namespace hocp {

namespace {

using nlohmann::json;

std::string meshToBlob(const Mesh& m)
{
  std::string b;
  auto put = [&b](const void* p, std::size_t n) { b.append(static_cast<const char*>(p), n); };
  const std::uint32_t nv = std::uint32_t(m.vertices.size()), nt = std::uint32_t(m.triangles.size());
  put(&nv, 4);
  for (const auto& v : m.vertices)
    put(v.data(), 12);
  put(&nt, 4);
  for (const auto& t : m.triangles)
    put(t.data(), 12);
  return b;
}

Mesh meshFromBlob(const std::string& b, const std::string& path)
{
  Mesh m;
  std::size_t pos = 0;
  auto get = [&](void* p, std::size_t n) {
    if (b.size() - pos < n)
      throw Error("forest file '" + path + "': the model mesh is truncated");
    std::memcpy(p, b.data() + pos, n);
    pos += n;
  };
  std::uint32_t nv = 0, nt = 0;
  get(&nv, 4);
  if (std::uint64_t(nv) * 12 > b.size())
    throw Error("forest file '" + path + "': the model mesh claims too many vertices");
  m.vertices.resize(nv);
  for (auto& v : m.vertices)
    get(v.data(), 12);
  get(&nt, 4);
  if (std::uint64_t(nt) * 12 > b.size())
    throw Error("forest file '" + path + "': the model mesh claims too many triangles");
  m.triangles.resize(nt);
  for (auto& t : m.triangles) {
    get(t.data(), 12);
    if (t.minCoeff() < 0 || std::uint32_t(t.maxCoeff()) >= nv)
      throw Error("forest file '" + path + "': the model mesh has a face with a bad vertex index");
  }
  return m;
}

// A forest trained from a point cloud says so in its format name: readers from before
// point-cloud models refuse it ("not an iterative Hough forest") instead of loading a mesh
// without faces and rendering nothing. Mesh forests keep "hocp-ihf", so old files load.
constexpr const char* kFormatMesh = "hocp-ihf";
constexpr const char* kFormatCloud = "hocp-ihf-cloud";

json toJson(const IhfModel& m)
{
  const auto& o = m.options;
  json model = {{"name", m.info.name},
                {"diameter_m", m.info.diameter},
                {"centre_m", {m.info.centre.x(), m.info.centre.y(), m.info.centre.z()}}};
  if (m.fromCloud())
    model["point_spacing_m"] = m.cloud.spacing;
  json header = {{"format", m.fromCloud() ? kFormatCloud : kFormatMesh}, {"model", model}};
  detail::writeTrainingFields(o, header); // every plain option, at its key
  if (o.view_cone_deg < 180) {            // absent: every view (and files from before the cone)
    header["views"]["cone_axis"] = {o.view_cone_axis.x(), o.view_cone_axis.y(), o.view_cone_axis.z()};
    header["views"]["cone_deg"] = o.view_cone_deg;
  }
  // JSON has no infinity: a threshold is written only when there is one.
  header["hocp"]["max_abs_weight"] =
      o.hocp.needsWeights() && std::isfinite(o.hocp.max_abs_weight) ? json(o.hocp.max_abs_weight) : json(nullptr);
  // The store bins a farthest-member patch with its own shells: files from before say nothing.
  if (o.hocp.r_max == RMaxMode::FarthestMember)
    header["hocp"]["farthest_shells_per_patch"] = true;
  // Absent: trained on the object alone (and files from before clutter training).
  if (o.clutteredViews()) {
    if (!o.occluder_meshes.empty()) {
      std::vector<std::string> names;
      for (const Mesh& mesh : o.occluder_meshes)
        names.push_back(mesh.name);
      header["clutter"]["occluder_meshes"] = names;
    }
  }
  return header;
}

template <typename T>
T field(const json& j, const char* key, const std::string& path)
{
  if (!j.is_object() || !j.contains(key))
    throw Error("forest file '" + path + "': header has no '" + key + "'");
  return detail::headerValue<T>(j.at(key), "forest file '" + path + "': header field '" + key + "'");
}

// Returns true for a point-cloud model (the blob then holds its points).
bool fromJson(const json& j, IhfModel& m, const std::string& path)
{
  const std::string format = field<std::string>(j, "format", path);
  if (format != kFormatMesh && format != kFormatCloud)
    throw Error("forest file '" + path + "': not an iterative Hough forest");
  const bool cloud = format == kFormatCloud;
  const json& model = j.at("model");
  if (cloud) {
    m.cloud.spacing = field<double>(model, "point_spacing_m", path);
    if (!(m.cloud.spacing > 0) || !std::isfinite(m.cloud.spacing))
      throw Error("forest file '" + path + "': bad point spacing of the point-cloud model");
  }
  m.info.name = field<std::string>(model, "name", path);
  m.info.diameter = field<double>(model, "diameter_m", path);
  const auto c = field<std::vector<double>>(model, "centre_m", path);
  if (c.size() != 3 || !(m.info.diameter > 0))
    throw Error("forest file '" + path + "': bad model centre or diameter");
  m.info.centre = Eigen::Vector3d(c[0], c[1], c[2]);
  auto& o = m.options;
  detail::readTrainingFields(j, o, path); // every plain option, at its key
  const json& v = j.at("views");
  if (v.contains("cone_deg")) {
    o.view_cone_deg = field<double>(v, "cone_deg", path);
    const auto a = field<std::vector<double>>(v, "cone_axis", path);
    if (a.size() != 3)
      throw Error("forest file '" + path + "': the view cone's axis needs 3 numbers");
    o.view_cone_axis = Eigen::Vector3d(a[0], a[1], a[2]);
  }
  const json& h = j.at("hocp");
  // Optional (files written before the weight options existed have neither).
  if (h.contains("max_abs_weight") && !h.at("max_abs_weight").is_null()) {
    o.hocp.max_abs_weight = field<float>(h, "max_abs_weight", path);
    if (!(o.hocp.max_abs_weight > 0))
      throw Error("forest '" + path + "': max_abs_weight must be > 0");
  }
  // A build before the refusal trained such a file on another descriptor than it records;
  // so did every build before the store took the farthest-member shells (no marker).
  detail::refuseUnstorableDescriptor(o.hocp, "forest '" + path + "'");
  if (o.hocp.r_max == RMaxMode::FarthestMember &&
      !(h.contains("farthest_shells_per_patch") && h.at("farthest_shells_per_patch") == true))
    throw Error("forest '" + path +
                "': r_max = farthest, trained by a build whose patch store binned every member "
                "with the fixed r_max (another descriptor than the header records); train it again");
  if (j.contains("clutter")) {
    const json& c = j.at("clutter");
    // A clutter block names what the copies were: the table reads them, but they must be there.
    for (const char* key : {"occlusion", "background_patches"})
      if (!c.is_object() || !c.contains(key))
        throw Error("forest file '" + path + "': header has no 'clutter/" + key + "'");
    // Absent in the first clutter forests, which normalised the cluttered views at every scale.
    if (!c.contains("scales"))
      o.clutter_scales = o.scales;
    if (c.contains("occluder_meshes"))
      for (const std::string& name : field<std::vector<std::string>>(c, "occluder_meshes", path)) {
        o.occluder_meshes.emplace_back();
        o.occluder_meshes.back().name = name; // the geometry is not stored
      }
  }
  try {
    o.validate();
  }
  catch (const Error& e) {
    throw Error("forest file '" + path + "': " + e.what());
  }
  return cloud;
}

} // namespace

void IhfModel::save(const std::string& path) const
{
  Mesh points; // a point-cloud model is stored as the vertices of a mesh without faces
  if (fromCloud())
    points.vertices = cloud.points;
  ml::saveForest(path, forest, toJson(*this).dump(), meshToBlob(fromCloud() ? points : mesh));
}

std::shared_ptr<IhfModel> IhfModel::load(const std::string& path)
{
  auto m = std::make_shared<IhfModel>();
  std::string blob;
  const std::string header = ml::loadForest(path, m->forest, &blob);
  json j;
  try {
    j = json::parse(header);
  }
  catch (const json::exception&) {
    throw Error("forest file '" + path + "': the header is not valid JSON");
  }
  bool cloud = false;
  try {
    cloud = fromJson(j, *m, path);
  }
  catch (const json::exception& e) {
    throw Error("forest file '" + path + "': incomplete header (" + e.what() + ")");
  }
  m->mesh = meshFromBlob(blob, path);
  m->mesh.name = m->info.name;
  if (cloud) {
    // The points travel as the vertices of a mesh without faces.
    if (!m->mesh.triangles.empty())
      throw Error("forest file '" + path + "': a point-cloud model with faces");
    m->cloud.points = std::move(m->mesh.vertices);
    m->cloud.name = m->info.name;
    m->mesh = Mesh{};
    m->mesh.name = m->info.name;
    try {
      m->cloud.validate();
    }
    catch (const Error& e) {
      throw Error("forest file '" + path + "': " + e.what());
    }
  }
  if (m->forest.templates().dims() != m->options.hocp.d || m->forest.templates().grid() != m->options.grid)
    throw Error(
        "forest file '" + path + "': the trees were built for d = " + std::to_string(m->forest.templates().dims()) +
        ", grid " + std::to_string(m->forest.templates().grid()) +
        " but the header says d = " + std::to_string(m->options.hocp.d) + ", grid " + std::to_string(m->options.grid));
  if (m->forest.empty())
    throw Error("forest file '" + path + "' holds no trees");
  return m;
}

} // namespace hocp
