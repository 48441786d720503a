#pragma once
// Numbers written as option text (the inference options' string, the training options' field
// table): the shortest text that reads back as exactly the same double.
#include <cstdio>
#include <cstdlib>
#include <string>

namespace hocp::detail {

inline std::string exactText(double v)
{
  char buf[40];
  for (int digits : {6, 15, 17}) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v)
      break;
  }
  return buf;
}

} // namespace hocp::detail
