// Baseline "icp": pcl::IterativeClosestPoint from the crop's centroid with the identity
// rotation (or from MethodInput::initial_guess when one is given).
#include "baselines.h"

#include <pcl/common/centroid.h>

namespace hocp::eval::detail {

namespace {

class IcpMethod : public RegistrationMethod {
public:
  std::string name() const override { return "icp"; }
  bool concurrentEstimates() const override { return true; }

protected:
  void train(const ObjectModel&) override {}

  MethodResult run(const MethodInput& in) override
  {
    MethodResult r;
    const auto& crop = *in.crop;
    if (crop.size() < 10) {
      r.error = "crop has fewer than 10 points";
      return r;
    }
    Pose init = Pose::Identity();
    if (in.initial_guess)
      init = *in.initial_guess;
    else {
      Eigen::Vector4f c;
      pcl::compute3DCentroid(crop, c);
      init.translation() = c.head<3>().cast<double>() - modelCentre(*in.model);
    }
    const RefineResult ref = refineIcp(*in.model, crop, init, 0.25);
    if (!ref.converged) {
      r.error = "ICP did not converge";
      return r;
    }
    r.ok = true;
    r.pose = ref.pose;
    r.score = supportScore(*in.model, crop, r.pose);
    return r;
  }
};

} // namespace

std::unique_ptr<RegistrationMethod> makeIcpMethod() { return std::make_unique<IcpMethod>(); }

} // namespace hocp::eval::detail
