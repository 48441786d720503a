// libFuzzer target: see fuzz_entries.h (fuzzDepthInput) and fuzz/README.md.
#include "fuzz_entries.h"

extern "C" int LLVMFuzzerInitialize(int*, char***)
{
  hocp::fuzz::fuzzDepthInputInit(); // trains the tiny forest once
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
  return hocp::fuzz::fuzzDepthInput(data, size);
}
