// Renders a box with the installed library and checks the centre depth.
#include <hocp/render/rasterizer.h>

#include <cmath>
#include <cstdio>

int main()
{
  const hocp::Intrinsics K = hocp::Intrinsics::linemod();
  const hocp::Mesh box = hocp::makeBox({0.1f, 0.1f, 0.1f});
  hocp::Pose pose = hocp::Pose::Identity();
  pose.translation() = Eigen::Vector3d(0, 0, 1.0);
  const hocp::DepthImage depth = hocp::DepthRenderer(K).render(box, pose);
  const float z = depth(int(K.cx), int(K.cy));
  std::printf("consumer: centre depth %.4f m (expected 0.9500)\n", z);
  return std::abs(z - 0.95f) < 1e-4f ? 0 : 1;
}
