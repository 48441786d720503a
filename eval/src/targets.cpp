#include <hocp/eval/targets.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

namespace hocp::eval {

namespace {

std::uint64_t hashKey(std::uint64_t seed, int a, int b, int c, int stream)
{
  std::uint64_t h = splitmix64(seed);
  for (int v : {a, b, c, stream})
    h = splitmix64(h ^ std::uint64_t(std::uint32_t(v)));
  return h;
}

} // namespace

std::uint64_t splitmix64(std::uint64_t x)
{
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

double hashUniform(std::uint64_t seed, int a, int b, int c, int stream)
{
  return double(hashKey(seed, a, b, c, stream) >> 11) * 0x1.0p-53;
}

Box coarseBox(const Box& b, std::uint64_t seed, int scene_id, int im_id, int instance, double enlarge, double max_shift)
{
  const double w = b.width, h = b.height;
  const double sx = (2 * hashUniform(seed, scene_id, im_id, instance, 1) - 1) * max_shift;
  const double sy = (2 * hashUniform(seed, scene_id, im_id, instance, 2) - 1) * max_shift;
  const double x0 = b.x - enlarge * w + sx * w, x1 = b.x + w + enlarge * w + sx * w;
  const double y0 = b.y - enlarge * h + sy * h, y1 = b.y + h + enlarge * h + sy * h;
  Box out;
  out.x = int(std::floor(x0));
  out.y = int(std::floor(y0));
  out.width = int(std::ceil(x1)) - out.x;
  out.height = int(std::ceil(y1)) - out.y;
  return out;
}

std::vector<Target> selectTargets(const std::vector<bop::Scene>& scenes, const TargetOptions& o)
{
  const std::set<int> objects(o.objects.begin(), o.objects.end());
  const std::set<int> frames(o.frames.begin(), o.frames.end());
  std::vector<Target> out;
  for (const auto& scene : scenes)
    for (const auto& [im_id, frame] : scene.frames) {
      if (!frames.empty() && !frames.count(im_id))
        continue;
      if ((o.half == FrameHalf::Tune && im_id >= kFirstCheckImageId) ||
          (o.half == FrameHalf::Check && im_id < kFirstCheckImageId))
        continue;
      for (std::size_t i = 0; i < frame.gt.size(); ++i) {
        const auto& gt = frame.gt[i];
        if (!objects.empty() && !objects.count(gt.obj_id))
          continue;
        if (frame.info.size() != frame.gt.size())
          throw Error("scene " + std::to_string(scene.scene_id) + " image " + std::to_string(im_id) +
                      ": scene_gt_info.json is missing or does not match scene_gt.json "
                      "(visibility is needed to choose targets)");
        const auto& info = frame.info[i];
        if (info.visib_fract < o.min_visib_fract || info.bbox_obj.empty())
          continue;
        const double z = gt.pose.translation().z();
        if ((o.min_depth > 0 && z < o.min_depth) || (o.max_depth > 0 && z > o.max_depth))
          continue;
        Target t;
        t.scene_id = scene.scene_id;
        t.im_id = im_id;
        t.obj_id = gt.obj_id;
        t.instance = int(i);
        t.gt_pose = gt.pose;
        t.visib_fract = info.visib_fract;
        t.bbox_obj = info.bbox_obj;
        t.box = coarseBox(info.bbox_obj, o.seed, t.scene_id, im_id, t.instance, o.enlarge, o.max_shift)
                    .clipped(frame.K.width, frame.K.height);
        if (!t.box.empty())
          out.push_back(t);
      }
    }
  auto key = [](const Target& t) { return std::tie(t.scene_id, t.im_id, t.instance); };
  std::sort(out.begin(), out.end(), [&](const Target& a, const Target& b) { return key(a) < key(b); });
  if (o.max_targets > 0 && out.size() > o.max_targets) {
    auto h = [&](const Target& t) { return hashKey(o.seed, t.scene_id, t.im_id, t.instance, 7); };
    std::stable_sort(out.begin(), out.end(), [&](const Target& a, const Target& b) { return h(a) < h(b); });
    out.resize(o.max_targets);
    std::sort(out.begin(), out.end(), [&](const Target& a, const Target& b) { return key(a) < key(b); });
  }
  return out;
}

} // namespace hocp::eval
