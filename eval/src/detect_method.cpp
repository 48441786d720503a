#include <hocp/eval/detect_method.h>

#include <hocp/detection/detector.h>

#include <map>

namespace hocp::eval {

namespace {

class DetectMethod : public RegistrationMethod {
public:
  DetectMethod(DetectorOptions options, std::shared_ptr<ForestSource> forests)
      : options_(std::move(options)), forests_(std::move(forests))
  {
  }
  std::string name() const override { return "detect"; }
  bool findsWithoutBox() const override { return true; }
  // Detector::detect() is const and thread-safe once its object is added.
  bool concurrentEstimates() const override { return true; }

protected:
  void train(const ObjectModel& model) override
  {
    auto detector = std::make_shared<Detector>(options_);
    detector->addObject(model.obj_id, forests_->get(model.obj_id));
    const auto lock = preparationLock();
    detectors_[model.obj_id] = std::move(detector);
  }

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    if (!in.depth)
      throw Error("detect: no depth image");
    const DetectionResult found = detectors_.at(in.model->obj_id)->detect(*in.depth, in.K);
    // The stages as the detector times them; registration = forest + refinement + the rest.
    r.stages = {{"proposals", found.seconds_proposals},
                {"forest", found.seconds_forest},
                {"pool refine + score", found.seconds_refine},
                {"suppression", found.seconds_suppression}};
    if (found.instances.empty()) {
      r.error = "detect: no instance of the object in the image (" + std::to_string(found.proposals.size()) +
                " proposals, " + std::to_string(found.registrations) + " registrations)";
      return r;
    }
    for (const DetectedInstance& d : found.instances) // best confidence first
      r.hypotheses.push_back({d.pose, d.confidence});
    r.ok = true;
    r.pose = r.hypotheses.front().pose;
    r.score = r.hypotheses.front().score;
    return r;
  }

private:
  DetectorOptions options_;
  std::shared_ptr<ForestSource> forests_;
  std::map<int, std::shared_ptr<const Detector>> detectors_;
};

} // namespace

void registerDetectMethod(std::shared_ptr<ForestSource> forests)
{
  registerMethod("detect", MethodFactory([forests](MethodOptions& o) -> std::unique_ptr<RegistrationMethod> {
                   const std::string dir = o.text("forests", "");
                   DetectorOptions options;
                   options.min_confidence = -1; // localization: the best instance, whatever its confidence
                   for (const auto& [key, value] : o.takeUnread())
                     setIhfOption(options.ihf, key, value); // names the key it does not know
                   Detector check(options);                 // options out of range fail here, not on every target
                   return std::make_unique<DetectMethod>(options,
                                                         dir.empty() ? forests : std::make_shared<ForestSource>(dir));
                 }));
}

} // namespace hocp::eval
