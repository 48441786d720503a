// Writes the generated seed corpora: fuzz_make_seeds <corpus dir> fills <dir>/forest_load
// and <dir>/depth_input (the BOP seeds in fuzz/corpus/bop_reader are hand-written JSON).
// The inputs follow the layouts of fuzz_entries.h / fuzz/README.md.
#include "fuzz_entries.h"

#include <hocp/eval/bop.h>
#include <hocp/render/rasterizer.h>
#include <hocp/render/synthetic.h>
#include <hocp/render/view_sphere.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

namespace fs = std::filesystem;
using namespace hocp;

namespace {

void write(const fs::path& path, const std::string& bytes)
{
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
  if (!f)
    throw Error("cannot write " + path.string());
  std::printf("%6zu  %s\n", bytes.size(), path.string().c_str());
}

std::string readFile(const std::string& path)
{
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

template <typename T>
void put(std::string& s, T v)
{
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

void forestSeeds(const fs::path& dir)
{
  fs::create_directories(dir);
  const std::string file = fuzz::makeSeedForestFile();
  const std::string payload = fuzz::forestPayload(file);
  write(dir / "valid_file", "R" + file);
  write(dir / "valid_payload", "P" + payload);
  write(dir / "truncated_header", "R" + file.substr(0, 16));
  write(dir / "truncated_file", "R" + file.substr(0, file.size() / 2));
  write(dir / "truncated_payload", "P" + payload.substr(0, payload.size() / 2));
  std::string damaged = file;
  damaged[damaged.size() / 2] ^= 0x5a;
  write(dir / "damaged_checksum", "R" + damaged);
  // Format version 2 (leaves with foreground probabilities): the file, and its payload
  // framed as version 2 by the leading '2'.
  const std::string file_v2 = fuzz::makeSeedForestFile(true);
  write(dir / "valid_file_v2", "R" + file_v2);
  write(dir / "valid_payload_v2", "2" + fuzz::forestPayload(file_v2));
  // Payload: empty header and blob, d = 8, grid 1, eps 2, no templates, no trees.
  std::string minimal;
  put(minimal, std::uint32_t(0));
  put(minimal, std::uint32_t(0));
  put(minimal, std::uint32_t(8));
  put(minimal, std::uint32_t(1));
  put(minimal, 2.f);
  put(minimal, std::uint32_t(0));
  put(minimal, std::uint32_t(0));
  write(dir / "minimal_payload", "P" + minimal);
}

// The parameter block of fuzzDepthInput in its "derived intrinsics" form.
struct DepthParams {
  std::uint8_t flags = 0, w = 31, h = 31;                       // image 32 x 32
  std::uint8_t kmode = 0, fx = 76, fy = 76, cx = 128, cy = 128; // fx = (0.25 + 76 / 16) 32 = 160
  std::uint8_t bmode = 0;
  std::int8_t bx = 0, by = 0;
  std::uint8_t bw = 32, bh = 32;
  std::uint8_t o1 = 0x25, o2 = 0x0A; // 1 iteration, stride 2, verify; top_k 3, 2 rotations

  std::string bytes() const
  {
    std::string s{char(flags), char(w),  char(h),  char(kmode), char(fx), char(fy), char(cx), char(cy),
                  char(bmode), char(bx), char(by), char(bw),    char(bh), char(o1), char(o2)};
    return s;
  }
};

void depthSeeds(const fs::path& dir)
{
  fs::create_directories(dir);
  // The demo object seen from above at 0.8 m by a 32 x 32 camera with the seeds' intrinsics.
  Intrinsics K;
  K.width = K.height = 32;
  K.fx = K.fy = (0.25 + 76 / 16.0) * 32;
  K.cx = K.cy = 128 / 255.0 * 32;
  const Mesh object = makeDemoObject();
  const Pose pose = lookAtPose(Eigen::Vector3d(1, -1, 0.8).normalized(), 0.8, 0);
  const DepthImage depth = DepthRenderer(K).render(object, pose);

  std::string u16, f32;
  for (float z : depth.data) {
    put(u16, std::uint16_t(std::lround(z * 1e3)));
    put(f32, z);
  }
  DepthParams p;
  write(dir / "u16_object", p.bytes() + u16);

  DepthParams o = p;
  o.flags = 0x02; // organized-points overload, box partly outside the image
  o.bx = -6;
  o.by = 4;
  o.bw = 30;
  o.o1 = 0x81; // 1 iteration, fresh clutter removal, no verify
  write(dir / "organized_box_outside", o.bytes() + u16);

  // Float depth with NaN, inf and negative values sprinkled in.
  std::string bad = f32;
  const float specials[3] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), -0.5f};
  for (std::size_t i = 0; i < depth.data.size(); i += 37)
    std::memcpy(&bad[4 * i], &specials[i % 3], 4);
  DepthParams f = p;
  f.flags = 0x01;
  write(dir / "f32_specials", f.bytes() + bad);

  // Raw float intrinsics and an explicit intrinsics size.
  std::string raw;
  raw += char(0x00);
  raw += char(31);
  raw += char(31);
  raw += char(0x05);
  for (float v : {float(K.fx), float(K.fy), float(K.cx), float(K.cy), 0.5f})
    put(raw, v);
  put(raw, std::int16_t(32));
  put(raw, std::int16_t(32));
  raw += std::string{char(0), char(0), char(0), char(32), char(32), char(0x04), char(0x01)};
  write(dir / "raw_intrinsics", raw + u16);

  // A box of raw int32s that overflows when added up.
  std::string huge{char(0x00), char(31), char(31), char(0x00), char(76), char(76), char(128), char(128), char(0x01)};
  for (std::int32_t v : {2147483600, -5, 2147483647, 40})
    put(huge, v);
  huge += std::string{char(0), char(0)};
  write(dir / "huge_box", huge + u16);

  // PNG mode: a 16-bit depth PNG, an 8-bit PNG (refused), a PNG cut short.
  const std::string tmp = fuzz::scratchDir() + "/seed.png";
  bop::writeDepthPng(tmp, depth);
  const std::string png16 = readFile(tmp);
  DepthParams q = p;
  q.flags = 0x80;
  write(dir / "png16_object", q.bytes() + png16);
  write(dir / "png16_truncated", q.bytes() + png16.substr(0, png16.size() / 2));
  Image<std::uint8_t> mask(8, 8, 0);
  for (int i = 0; i < 8; ++i)
    mask(i, i) = 1;
  bop::writeMaskPng(tmp, mask);
  write(dir / "png8_mask", q.bytes() + readFile(tmp));

  // A 1 x 1 image of one depth value.
  write(dir / "one_pixel", std::string{char(0), char(0), char(0), char(0), char(16), char(16), char(0), char(0),
                                       char(2), char(0), char(0), char(0x20), char(0x03)});
}

} // namespace

int main(int argc, char** argv)
{
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <corpus dir>   (e.g. fuzz/corpus)\n", argv[0]);
    return 2;
  }
  try {
    forestSeeds(fs::path(argv[1]) / "forest_load");
    depthSeeds(fs::path(argv[1]) / "depth_input");
  }
  catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
