// libFuzzer target: see fuzz_entries.h (fuzzForestLoad) and fuzz/README.md.
#include "fuzz_entries.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
  return hocp::fuzz::fuzzForestLoad(data, size);
}
