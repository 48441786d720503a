#include <hocp/ml/forest_io.h>

#include <hocp/core/atomic_file.h>
#include <hocp/core/camera.h>

#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

namespace hocp::ml {

namespace {

constexpr char kMagic[8] = {'H', 'O', 'C', 'P', 'I', 'H', 'F', '\0'};

std::uint64_t fnv1a(const char* data, std::size_t n)
{
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= std::uint8_t(data[i]);
    h *= 1099511628211ull;
  }
  return h;
}

class Writer {
public:
  template <typename T>
  void put(const T& v)
  {
    static_assert(std::is_trivially_copyable<T>::value, "plain data only");
    buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void putBytes(const void* p, std::size_t n) { buf_.append(static_cast<const char*>(p), n); }
  std::string& str() { return buf_; }

private:
  std::string buf_;
};

class Reader {
public:
  Reader(const char* data, std::size_t size, std::size_t base, const std::string& name)
      : p_(data), size_(size), base_(base), name_(name)
  {
  }
  [[noreturn]] void fail(const std::string& what) const
  {
    throw Error("forest file '" + name_ + "': " + what + " (at byte " + std::to_string(base_ + pos_) + ")");
  }
  template <typename T>
  T get(const char* what)
  {
    if (size_ - pos_ < sizeof(T))
      fail(std::string("truncated while reading ") + what);
    T v;
    std::memcpy(&v, p_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  /** A count of elements of `elem_size` bytes that must still fit in the file. */
  std::uint32_t count(const char* what, std::size_t elem_size)
  {
    const auto n = get<std::uint32_t>(what);
    if (elem_size > 0 && std::uint64_t(n) * elem_size > size_ - pos_)
      fail(std::string(what) + " claims " + std::to_string(n) + " entries, more than the file holds");
    return n;
  }
  void getBytes(void* out, std::size_t n, const char* what)
  {
    if (size_ - pos_ < n)
      fail(std::string("truncated while reading ") + what);
    std::memcpy(out, p_ + pos_, n);
    pos_ += n;
  }
  bool done() const { return pos_ == size_; }

private:
  const char* p_;
  std::size_t size_, pos_ = 0, base_;
  std::string name_;
};

} // namespace

void saveForest(const std::string& path, const HoughForest& forest, const std::string& header_json,
                const std::string& blob)
{
  // Version 1 has no foreground probabilities: a forest without background stays readable
  // by builds from before them.
  const std::uint32_t version = forest.knowsBackground() ? kForestFormatVersion : 1;
  Writer w;
  w.put(std::uint32_t(header_json.size()));
  w.putBytes(header_json.data(), header_json.size());
  w.put(std::uint32_t(blob.size()));
  w.putBytes(blob.data(), blob.size());
  const PatchStore& t = forest.templates();
  w.put(std::uint32_t(t.dims()));
  w.put(std::uint32_t(t.grid()));
  w.put(forest.depthEps());
  w.put(std::uint32_t(t.size()));
  const std::size_t cells = std::size_t(t.grid()) * t.grid();
  // Templates: window, histogram and cell slab masks (all that the split test reads).
  for (std::size_t k = 0; k < t.size(); ++k) {
    w.put(std::int32_t(t.window(int(k))));
    w.putBytes(t.histogram(int(k)), std::size_t(t.dims()) * sizeof(std::uint16_t));
    const auto* c = t.cells(int(k));
    for (std::size_t i = 0; i < cells; ++i)
      w.put(c[i].slabs);
  }
  w.put(std::uint32_t(forest.trees().size()));
  for (const Tree& tree : forest.trees()) {
    w.put(std::int32_t(tree.depth));
    w.put(std::uint32_t(tree.nodes.size()));
    for (const TreeNode& n : tree.nodes) {
      w.put(n.left);
      w.put(n.right);
      w.put(n.template_id);
      w.put(n.threshold);
      w.put(n.leaf);
    }
    w.put(std::uint32_t(tree.leaves.size()));
    for (const Leaf& l : tree.leaves) {
      w.put(l.weight);
      if (version >= 2)
        w.put(l.foreground);
      w.put(std::uint32_t(l.votes.size()));
      for (const Vote& v : l.votes) {
        w.putBytes(v.offset.data(), 3 * sizeof(float));
        w.putBytes(v.rotation.coeffs().data(), 4 * sizeof(float));
      }
    }
  }
  writeStringAtomically(path, frameForestPayload(w.str(), version));
}

std::string frameForestPayload(const std::string& payload, std::uint32_t version)
{
  Writer file;
  file.putBytes(kMagic, 8);
  file.put(version);
  file.put(std::uint64_t(payload.size()));
  file.putBytes(payload.data(), payload.size());
  file.put(fnv1a(payload.data(), payload.size()));
  return file.str();
}

std::string loadForestFromBytes(const std::string& bytes, const std::string& name, HoughForest& forest,
                                std::string* blob)
{
  Reader head(bytes.data(), bytes.size(), 0, name);
  char magic[8];
  head.getBytes(magic, 8, "the magic number");
  if (std::memcmp(magic, kMagic, 8) != 0)
    head.fail("not a HoCP forest file (bad magic number)");
  const auto version = head.get<std::uint32_t>("the format version");
  if (version > kForestFormatVersion)
    head.fail("format version " + std::to_string(version) + " is newer than this build reads (" +
              std::to_string(kForestFormatVersion) + ")");
  if (version < 1)
    head.fail("unsupported format version " + std::to_string(version));
  const auto payload_size = head.get<std::uint64_t>("the payload size");
  const std::size_t header_bytes = 8 + 4 + 8;
  if (bytes.size() < header_bytes + 8 || payload_size != bytes.size() - header_bytes - 8)
    head.fail("the file is " + std::to_string(bytes.size()) + " bytes but claims a payload of " +
              std::to_string(payload_size) + " (truncated or padded)");
  const char* payload = bytes.data() + header_bytes;
  std::uint64_t stored;
  std::memcpy(&stored, payload + payload_size, 8);
  if (stored != fnv1a(payload, payload_size))
    head.fail("checksum mismatch: the file is damaged");

  Reader r(payload, payload_size, header_bytes, name);
  const auto json_len = r.count("the header", 1);
  std::string header(json_len, '\0');
  r.getBytes(header.data(), json_len, "the header");
  const auto blob_len = r.count("the model data", 1);
  std::string blob_data(blob_len, '\0');
  r.getBytes(blob_data.data(), blob_len, "the model data");
  const auto dims = r.get<std::uint32_t>("d");
  const auto grid = r.get<std::uint32_t>("the grid size");
  if (dims < 1 || dims > 65535 || grid < 1 || grid > 64)
    r.fail("implausible d = " + std::to_string(dims) + " or grid = " + std::to_string(grid));
  const auto eps = r.get<float>("the depth tolerance");
  // PatchStore::distance turns eps into a count of depth slabs (an int, and a loop bound):
  // a NaN, infinite or huge tolerance would overflow it (found by fuzz/fuzz_forest_load).
  if (!(eps >= 0.f && eps <= 64.f))
    r.fail("implausible depth tolerance " + std::to_string(eps) + " (expected 0..64 lattice cells)");
  PatchStore templates{int(dims), int(grid)};
  const std::size_t cells = std::size_t(grid) * grid;
  const auto n_templates = r.count("templates", 4 + std::size_t(dims) * 2 + cells * 4);
  std::vector<std::uint16_t> hist(dims);
  std::vector<std::uint32_t> slabs(cells);
  for (std::uint32_t k = 0; k < n_templates; ++k) {
    const auto window = r.get<std::int32_t>("a template window");
    if (window < 1 || window > 100000)
      r.fail("template " + std::to_string(k) + " has an implausible window " + std::to_string(window));
    r.getBytes(hist.data(), hist.size() * sizeof(std::uint16_t), "a template histogram");
    r.getBytes(slabs.data(), slabs.size() * sizeof(std::uint32_t), "template cells");
    templates.addTemplate(window, hist.data(), slabs.data());
  }
  const auto n_trees = r.count("trees", 12);
  std::vector<Tree> trees(n_trees);
  for (std::uint32_t t = 0; t < n_trees; ++t) {
    Tree& tree = trees[t];
    tree.depth = r.get<std::int32_t>("a tree depth");
    const auto n_nodes = r.count("nodes", 20);
    if (n_nodes == 0)
      r.fail("tree " + std::to_string(t) + " has no nodes");
    tree.nodes.resize(n_nodes);
    for (auto& n : tree.nodes) {
      n.left = r.get<std::int32_t>("a node");
      n.right = r.get<std::int32_t>("a node");
      n.template_id = r.get<std::int32_t>("a node");
      n.threshold = r.get<float>("a node");
      n.leaf = r.get<std::int32_t>("a node");
    }
    const auto n_leaves = r.count("leaves", version >= 2 ? 12 : 8);
    tree.leaves.resize(n_leaves);
    for (auto& l : tree.leaves) {
      l.weight = r.get<float>("a leaf weight");
      if (version >= 2) {
        l.foreground = r.get<float>("a leaf's foreground probability");
        if (!(l.foreground >= 0.f && l.foreground <= 1.f))
          r.fail("a leaf's foreground probability " + std::to_string(l.foreground) + " is outside [0, 1]");
      }
      const auto n_votes = r.count("votes", 28);
      l.votes.resize(n_votes);
      for (auto& v : l.votes) {
        r.getBytes(v.offset.data(), 3 * sizeof(float), "a vote");
        r.getBytes(v.rotation.coeffs().data(), 4 * sizeof(float), "a vote");
      }
    }
    // Structure: children point forward (no cycles), leaves and templates exist.
    for (std::size_t i = 0; i < tree.nodes.size(); ++i) {
      const TreeNode& n = tree.nodes[i];
      const std::string where = "tree " + std::to_string(t) + " node " + std::to_string(i);
      if (n.leaf >= 0) {
        if (std::uint32_t(n.leaf) >= n_leaves)
          r.fail(where + " points to a missing leaf");
        continue;
      }
      if (n.left <= int(i) || n.right <= int(i) || std::uint32_t(n.left) >= n_nodes ||
          std::uint32_t(n.right) >= n_nodes)
        r.fail(where + " has invalid children");
      if (n.template_id < 0 || std::uint32_t(n.template_id) >= n_templates)
        r.fail(where + " points to a missing template");
    }
  }
  if (!r.done())
    r.fail("unexpected bytes after the last tree");
  forest.mutableTrees() = std::move(trees);
  forest.mutableTemplates() = std::move(templates);
  forest.setDepthEps(eps);
  if (blob)
    *blob = std::move(blob_data);
  return header;
}

std::string loadForest(const std::string& path, HoughForest& forest, std::string* blob)
{
  std::ifstream f(path, std::ios::binary);
  if (!f)
    throw Error("cannot open forest file '" + path + "'");
  const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return loadForestFromBytes(bytes, path, forest, blob);
}

} // namespace hocp::ml
