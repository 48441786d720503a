#pragma once
/** \file
 *  \brief Seconds since a steady-clock instant: the one timer of every measured time
 *  (estimates, their stages, preparations, whole runs). */

#include <chrono>

namespace hocp {

/** \brief The steady clock every stage time is read from. */
using StageClock = std::chrono::steady_clock;

/** \brief Seconds from `t` to now. */
inline double secondsSince(StageClock::time_point t)
{
  return std::chrono::duration<double>(StageClock::now() - t).count();
}

} // namespace hocp
