#pragma once
// One registration on several cores (IhfOptions::threads): contiguous chunks of a range,
// one per thread, so that results gathered in chunk order are those of one thread.
#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace hocp::detail {

/** \brief Threads to use for `requested` (0: every hardware thread), never more than the
 *  items. */
inline int threadsFor(int requested, std::size_t items)
{
  const int hw = int(std::max(1u, std::thread::hardware_concurrency()));
  const int t = requested > 0 ? requested : hw;
  return int(std::max<std::size_t>(1, std::min<std::size_t>(std::size_t(t), items)));
}

/** \brief Calls fn(chunk, begin, end) for `chunks` contiguous ranges covering [0, n), chunk
 *  0 on the calling thread and the others on threads of their own. The first exception a
 *  chunk throws is rethrown once all have ended. */
template <typename Fn>
void forChunks(int chunks, std::size_t n, Fn&& fn)
{
  chunks = std::max(1, chunks);
  const auto bounds = [&](int c) { return n * std::size_t(c) / std::size_t(chunks); };
  if (chunks == 1) {
    fn(0, std::size_t(0), n);
    return;
  }
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(chunks));
  std::vector<std::thread> pool;
  pool.reserve(std::size_t(chunks - 1));
  for (int c = 1; c < chunks; ++c)
    pool.emplace_back([&, c] {
      try {
        fn(c, bounds(c), bounds(c + 1));
      }
      catch (...) {
        errors[std::size_t(c)] = std::current_exception();
      }
    });
  try {
    fn(0, bounds(0), bounds(1));
  }
  catch (...) {
    errors[0] = std::current_exception();
  }
  for (auto& t : pool)
    t.join();
  for (const auto& e : errors)
    if (e)
      std::rethrow_exception(e);
}

} // namespace hocp::detail
