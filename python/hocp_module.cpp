// The `hocp` Python module (pybind11): forests, registration in a depth image, HoCP
// descriptors and the benchmark's methods on one target. numpy in and out, metres,
// poses as 4x4 model-to-camera matrices (BOP convention), as in the C++ API.
#include <hocp/detection/detector.h>
#include <hocp/eval/bop.h>
#include <hocp/eval/ihf_methods.h>
#include <hocp/eval/method.h>
#include <hocp/eval/targets.h>
#include <hocp/features/hocp.h>
#include <hocp/registration/ihf.h>
#include <hocp/render/pcl_conversions.h>
#include <hocp/render/synthetic.h>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <map>
#include <mutex>
#include <memory>
#include <string>
#include <vector>

namespace py = pybind11;
using namespace hocp;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

py::array_t<double> poseArray(const Pose& p)
{
  py::array_t<double> a({4, 4});
  auto m = a.mutable_unchecked<2>();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      m(r, c) = p(r, c);
  return a;
}

/** (fx, fy, cx, cy) for an image of width x height, BOP's pixel centre (0.5). */
Intrinsics intrinsicsOf(const std::vector<double>& K, int width, int height)
{
  if (K.size() != 4)
    throw std::invalid_argument("K is (fx, fy, cx, cy), got " + std::to_string(K.size()) + " numbers");
  Intrinsics in;
  in.fx = K[0];
  in.fy = K[1];
  in.cx = K[2];
  in.cy = K[3];
  in.width = width;
  in.height = height;
  in.validate();
  return in;
}

Box boxOf(const std::vector<int>& b)
{
  if (b.size() != 4)
    throw std::invalid_argument("box is (x, y, w, h), got " + std::to_string(b.size()) + " numbers");
  return Box{b[0], b[1], b[2], b[3]};
}

/** The depth image (H x W, metres) as the library's DepthImage: one copy of the floats. */
DepthImage depthOf(const FloatArray& depth)
{
  if (depth.ndim() != 2)
    throw std::invalid_argument("depth is an H x W array of metres, got " + std::to_string(depth.ndim()) +
                                " dimensions");
  DepthImage d(int(depth.shape(1)), int(depth.shape(0)), 0.f);
  std::memcpy(d.data.data(), depth.data(), d.data.size() * sizeof(float));
  return d;
}

FloatArray depthArray(const DepthImage& d)
{
  FloatArray a({d.height, d.width});
  std::memcpy(a.mutable_data(), d.data.data(), d.data.size() * sizeof(float));
  return a;
}

py::dict resultDict(const IhfResult& r)
{
  py::dict out;
  out["ok"] = r.ok;
  out["error"] = r.error;
  out["warning"] = r.warning;
  out["pose"] = poseArray(r.pose);
  out["score"] = r.score;
  out["output_iteration"] = r.output_iteration;
  out["stop"] = ihfStopName(r.stop);
  out["seconds"] = r.seconds;
  py::list iterations, hypotheses;
  for (const auto& it : r.iterations) {
    py::dict d;
    d["pose"] = poseArray(it.pose);
    d["score"] = it.score;
    d["pixels"] = it.pixels;
    d["patches"] = it.patches;
    d["seconds"] = it.seconds;
    d["seconds_features"] = it.seconds_features;
    d["seconds_forest"] = it.seconds_forest;
    d["seconds_modes"] = it.seconds_modes;
    d["seconds_removal"] = it.seconds_removal;
    py::array_t<bool> seen({py::ssize_t(it.seen.height), py::ssize_t(it.seen.width)});
    for (std::size_t i = 0; i < it.seen.data.size(); ++i)
      seen.mutable_data()[i] = it.seen.data[i] != 0;
    d["seen"] = seen; // box-sized: where this iteration's crop had depth
    iterations.append(d);
  }
  for (const auto& h : r.pool) {
    py::dict d;
    d["pose"] = poseArray(h.pose);
    d["score"] = h.score;
    d["votes"] = h.votes;
    d["fit"] = h.fit;
    hypotheses.append(d);
  }
  out["iterations"] = iterations;
  out["hypotheses"] = hypotheses;
  return out;
}

/** A trained forest, shared read-only (one serves many registrations). */
struct Forest {
  std::shared_ptr<const IhfModel> model;

  explicit Forest(std::shared_ptr<const IhfModel> m) : model(std::move(m)) {}

  static Forest load(const std::string& path) { return Forest(IhfModel::load(path)); }
  void save(const std::string& path) const { model->save(path); }
  py::array_t<float> points() const
  {
    const auto& p = model->points();
    py::array_t<float> a({py::ssize_t(p.size()), py::ssize_t(3)});
    std::memcpy(a.mutable_data(), p.data(), p.size() * 3 * sizeof(float));
    return a;
  }

  py::dict registerObject(const FloatArray& depth, const std::vector<double>& K, const std::vector<int>& box,
                          const std::string& options) const
  {
    const DepthImage d = depthOf(depth);
    const Intrinsics in = intrinsicsOf(K, d.width, d.height);
    const std::shared_ptr<const IhfEstimator> est = estimatorFor(options);
    IhfResult r;
    {
      py::gil_scoped_release release; // other Python threads run meanwhile
      r = est->estimate(d, in, boxOf(box));
    }
    return resultDict(r);
  }

private:
  // One estimator per options string, kept: its scratch memory serves the next calls.
  std::shared_ptr<std::mutex> mutex_ = std::make_shared<std::mutex>();
  std::shared_ptr<std::map<std::string, std::shared_ptr<const IhfEstimator>>> estimators_ =
      std::make_shared<std::map<std::string, std::shared_ptr<const IhfEstimator>>>();

  std::shared_ptr<const IhfEstimator> estimatorFor(const std::string& options) const
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    auto& e = (*estimators_)[options];
    if (!e) {
      IhfOptions o;
      setIhfOptions(o, options); // throws for an unknown key, naming it
      refuseHeldBackIterations(o, "register()");
      e = std::make_shared<const IhfEstimator>(model, o);
    }
    return e;
  }
};

LengthUnit unitOf(const std::string& units)
{
  if (units == "mm")
    return LengthUnit::Millimetres;
  if (units == "m")
    return LengthUnit::Metres;
  if (units == "auto")
    return LengthUnit::Auto;
  throw std::invalid_argument("units must be mm, m or auto, not '" + units + "'");
}

Forest train(const std::string& mesh_path, const std::string& units, const std::string& preset, double distance,
             std::uint64_t seed, int threads)
{
  const Mesh mesh = mesh_path.empty() ? makeDemoObject() : loadMesh(mesh_path, unitOf(units));
  IhfTrainingOptions o = IhfTrainingOptions::preset(preset, distance);
  o.seed = o.forest.seed = seed;
  o.forest.threads = threads;
  py::gil_scoped_release release;
  return Forest(trainIhf(mesh, o));
}

py::dict demoScene(std::uint64_t seed)
{
  ClutteredSceneOptions so;
  so.seed = seed;
  const auto scene = makeClutteredScene(makeDemoObject(), so);
  const Box box = eval::coarseBox(scene->object_box, seed, 0, 0, 0).clipped(scene->K.width, scene->K.height);
  py::dict out;
  out["depth"] = depthArray(scene->depth);
  out["K"] = std::vector<double>{scene->K.fx, scene->K.fy, scene->K.cx, scene->K.cy};
  out["box"] = std::vector<int>{box.x, box.y, box.width, box.height};
  out["pose"] = poseArray(scene->object_pose);
  out["visible_fraction"] = scene->visible_fraction;
  return out;
}

/** HoCP descriptors of a cloud: organized (H x W x 3) with a stride, or N x 3 with centres. */
py::dict descriptors(const FloatArray& points, int stride, const std::vector<int>& centres, int N, double g, int d,
                     const std::string& window)
{
  HoCPComputer c;
  c.normalization.N = N;
  c.normalization.depth_gate = false; // a cloud of the object: no clutter behind it to gate
  c.hocp.g = g;
  c.hocp.d = d;
  if (window == "fixed")
    c.hocp.window = WindowMode::Fixed;
  else if (window == "paper")
    c.hocp.window = WindowMode::PaperLiteral;
  else
    throw std::invalid_argument("window must be fixed or paper, not '" + window + "'");
  PointsView view;
  if (points.ndim() == 3 && points.shape(2) == 3)
    view = PointsView(points.data(), std::size_t(points.shape(0) * points.shape(1)), 3, int(points.shape(1)),
                      int(points.shape(0)));
  else if (points.ndim() == 2 && points.shape(1) == 3)
    view = PointsView(points.data(), std::size_t(points.shape(0)), 3);
  else
    throw std::invalid_argument("points are N x 3 or H x W x 3 (metres)");
  {
    py::gil_scoped_release release;
    if (!centres.empty())
      c.compute(view, centres);
    else if (view.organized())
      c.computeStride(view, stride);
    else { // every point a centre
      std::vector<int> all(view.count);
      for (std::size_t i = 0; i < all.size(); ++i)
        all[i] = int(i);
      c.compute(view, all);
    }
  }
  const PatchSet& p = c.patches();
  py::array_t<float> hist({py::ssize_t(p.n), py::ssize_t(p.d)});
  if (p.n)
    std::memcpy(hist.mutable_data(), p.histograms.data(), p.n * std::size_t(p.d) * sizeof(float));
  py::array_t<bool> valid(py::ssize_t(p.n));
  for (std::size_t i = 0; i < p.n; ++i)
    valid.mutable_at(py::ssize_t(i)) = p.valid[i] != 0;
  py::dict out;
  out["histograms"] = hist;
  out["valid"] = valid;
  out["centres"] = c.centreInputs();
  out["window"] = c.window();
  return out;
}

/** Detection without a box: several forests, every instance in a depth image. */
struct PyDetector {
  std::unique_ptr<Detector> detector;

  PyDetector(const std::vector<Forest>& forests, std::vector<int> ids, double min_confidence,
             const std::string& options)
  {
    if (forests.empty())
      throw std::invalid_argument("Detector needs at least one forest");
    if (ids.empty())
      for (std::size_t i = 0; i < forests.size(); ++i)
        ids.push_back(int(i) + 1);
    if (ids.size() != forests.size())
      throw std::invalid_argument("Detector: " + std::to_string(forests.size()) + " forests but " +
                                  std::to_string(ids.size()) + " ids");
    DetectorOptions o;
    o.min_confidence = min_confidence;
    setIhfOptions(o.ihf, options);
    detector = std::make_unique<Detector>(o);
    for (std::size_t i = 0; i < forests.size(); ++i)
      detector->addObject(ids[i], forests[i].model);
  }

  py::dict detect(const FloatArray& depth, const std::vector<double>& K) const
  {
    const DepthImage d = depthOf(depth);
    const Intrinsics in = intrinsicsOf(K, d.width, d.height);
    DetectionResult r;
    {
      py::gil_scoped_release release;
      r = detector->detect(d, in);
    }
    py::list instances;
    for (const auto& i : r.instances) {
      py::dict one;
      one["obj_id"] = i.obj_id;
      one["name"] = i.name;
      one["pose"] = poseArray(i.pose);
      one["confidence"] = i.confidence;
      one["calibrated"] = i.calibrated;
      one["score"] = i.score;
      one["explained_pixels"] = i.explained_pixels;
      instances.append(one);
    }
    py::dict out;
    out["instances"] = instances;
    out["proposals"] = r.proposals.size();
    out["registrations"] = r.registrations;
    out["seconds"] = r.seconds;
    return out;
  }
};

/** One benchmark method (eval's registry, as hocp_bench runs it) on one target. */
py::dict runMethod(const std::string& name, const FloatArray& depth, const std::vector<double>& K,
                   const std::vector<int>& box, const std::string& mesh_path, const std::string& units,
                   const Forest* forest, double box_margin)
{
  static const auto forests = [] {
    auto f = std::make_shared<eval::ForestSource>();
    eval::registerIhfMethods(f);
    return f;
  }();
  const DepthImage d = depthOf(depth);
  const Intrinsics in = intrinsicsOf(K, d.width, d.height);
  const Box b = boxOf(box).clipped(d.width, d.height);
  if (b.empty())
    throw std::invalid_argument("the box lies outside the image");
  if (const std::string problem = eval::boxMarginProblem(box_margin); !problem.empty())
    throw std::invalid_argument("box_margin: " + problem);
  Mesh mesh = mesh_path.empty() ? makeDemoObject() : loadMesh(mesh_path, unitOf(units));
  const double diameter = mesh.diameter();
  const eval::ObjectModel model = eval::makeObjectModel(1, std::move(mesh), diameter);
  if (forest)
    forests->add(1, forest->model);
  auto method = eval::createMethod(name);
  eval::MethodResult r;
  {
    py::gil_scoped_release release;
    method->prepare(model);
    eval::MethodInput input;
    input.depth = &d;
    input.K = in;
    input.box = b;
    input.box_margin = box_margin;
    input.crop = depthToCloud(d, in, b);
    input.model = &model;
    r = method->estimate(input);
  }
  py::dict out;
  out["ok"] = r.ok;
  out["error"] = r.error;
  out["pose"] = poseArray(r.pose);
  out["score"] = r.score;
  out["seconds"] = r.seconds;
  py::dict stages;
  for (const auto& s : r.stages)
    stages[py::str(s.name)] = s.seconds;
  out["stages"] = stages;
  return out;
}

} // namespace

PYBIND11_MODULE(hocp, m)
{
  m.doc() = "HoCP: 6-DoF object registration from depth images with an iterative Hough forest "
            "(Sahin et al., IROS 2016). Metres; poses are 4x4 model-to-camera matrices.";
  // hocp::Error and bad arguments reach Python as RuntimeError and ValueError.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p)
        std::rethrow_exception(p);
    }
    catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<Forest>(m, "Forest", "A trained iterative Hough forest and its object.")
      .def_static("load", &Forest::load, py::arg("path"), "Reads a .ihf file (hocp_train writes them).")
      .def("save", &Forest::save, py::arg("path"), "Writes a .ihf file (atomically).")
      .def_property_readonly("name", [](const Forest& f) { return f.model->info.name; })
      .def_property_readonly(
          "diameter", [](const Forest& f) { return f.model->info.diameter; }, "The object's diameter, metres.")
      .def_property_readonly("from_cloud", [](const Forest& f) { return f.model->fromCloud(); })
      .def_property_readonly("points", &Forest::points,
                             "The object's points (N x 3, model frame, metres): mesh vertices or the scan's points.")
      .def("register", &Forest::registerObject, py::arg("depth"), py::arg("K"), py::arg("box"), py::arg("options") = "",
           "Registers the object in depth (H x W float32, metres, 0 = no depth) with intrinsics K = "
           "(fx, fy, cx, cy) inside box = (x, y, w, h). options: inference options 'k=v,...' (hocp_register "
           "--ihf-options). Returns a dict: ok, error, warning, pose (4x4), score, output_iteration, stop, "
           "seconds, iterations and hypotheses (each a dict with its pose).");

  py::class_<PyDetector>(m, "Detector", "Detection without a box: every instance of several objects in a depth image.")
      .def(py::init<const std::vector<Forest>&, std::vector<int>, double, const std::string&>(), py::arg("forests"),
           py::arg("ids") = std::vector<int>{}, py::arg("min_confidence") = DetectorOptions{}.min_confidence,
           py::arg("options") = "",
           "forests: the objects' Forest; ids: their object ids (default 1, 2, ...); min_confidence: instances "
           "below it are not returned (uncalibrated, the confidence is the score); options: the forest's inference "
           "options per proposal, 'k=v,...'.")
      .def("detect", &PyDetector::detect, py::arg("depth"), py::arg("K"),
           "Every instance in depth (H x W float32, metres, 0 = no depth) with intrinsics K = (fx, fy, cx, cy). "
           "Returns a dict: instances (best confidence first, each a dict with obj_id, name, pose (4x4), "
           "confidence, calibrated, score, explained_pixels), proposals, registrations, seconds.");

  m.def("train", &train, py::arg("mesh") = "", py::arg("units") = "auto", py::arg("preset") = "quick",
        py::arg("distance") = 0.75, py::arg("seed") = 1, py::arg("threads") = 0,
        "Trains a forest for a mesh file (PLY, OBJ, STL; '' = the generated demo object). preset: quick "
        "(under a minute, views at `distance` metres), default or paper, as hocp_train --preset.");
  m.def("demo_scene", &demoScene, py::arg("seed") = 2,
        "The generated demo scene: a dict with depth (H x W, metres), K, box (the benchmark's coarse box), "
        "pose (the truth) and visible_fraction.");
  m.def("descriptors", &descriptors, py::arg("points"), py::arg("stride") = 6, py::arg("centres") = std::vector<int>{},
        py::arg("N") = 100, py::arg("g") = 1.0 / 3.0, py::arg("d") = 256, py::arg("window") = "fixed",
        "HoCP descriptors of a cloud (N x 3, or H x W x 3 organized, metres): patches at `centres` (point "
        "indices), else on the stride grid of an organized cloud, else at every point. Returns histograms "
        "(n x d float32), valid (n bools), centres and the window side.");
  m.def(
      "read_depth_png",
      [](const std::string& path, double scale) { return depthArray(bop::readDepthPng(path, scale)); }, py::arg("path"),
      py::arg("depth_scale") = 1.0,
      "A 16-bit depth PNG as H x W float32 metres (value * depth_scale = millimetres, as in BOP).");
  m.def(
      "write_depth_png",
      [](const std::string& path, const FloatArray& depth) { bop::writeDepthPng(path, depthOf(depth)); },
      py::arg("path"), py::arg("depth"), "Writes H x W metres as a 16-bit millimetre PNG (BOP).");
  m.def("run_method", &runMethod, py::arg("name"), py::arg("depth"), py::arg("K"), py::arg("box"), py::arg("mesh") = "",
        py::arg("units") = "auto", py::arg("forest") = nullptr, py::arg("box_margin") = -1.0,
        "Runs one of the benchmark's methods (hocp_bench's names: icp, pcl-ppf+icp, ihf, ...) on one target: "
        "the object's mesh file ('' = the demo object) and, for the ihf methods, its forest. box_margin: the box "
        "is the object's whole projection enlarged by this fraction of its size on each side, which the +refine "
        "methods' score weighs (0.1: made as hocp_bench's and demo_scene()'s boxes, as hocp_bench runs them); -1 "
        "(the default): the box says nothing of the object's extent.");
  m.def("method_names", [] {
    auto names = eval::methodNames();
    names.insert(names.end(), {"ihf-k0", "ihf", "ihf+icp", "ihf+refine"});
    return names;
  });
  m.attr("__version__") = "0.1.0";
}
