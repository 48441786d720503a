#include <hocp/core/atomic_file.h>
#include <hocp/core/camera.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

namespace hocp {

void writeFileAtomically(const std::string& path, const std::function<void(const std::string&)>& write)
{
  std::random_device rd;
  const std::string tmp = path + ".tmp" + std::to_string(rd() % 1000000);
  try {
    write(tmp);
  }
  catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw Error("cannot move '" + tmp + "' to '" + path + "': " + ec.message());
  }
}

void writeStringAtomically(const std::string& path, const std::string& content)
{
  writeFileAtomically(path, [&](const std::string& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f.write(content.data(), std::streamsize(content.size()));
    f.close();
    if (!f)
      throw Error("cannot write '" + tmp + "'");
  });
}

} // namespace hocp
