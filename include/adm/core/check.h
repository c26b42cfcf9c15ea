// Checks. ADM_CHECK guards public preconditions and is always on: it throws
// adm::InvalidInput with the given message. ADM_ASSERT guards internal invariants: it is
// compiled in only with ADM_INTERNAL_CHECKS (debug and sanitizer builds) and throws
// adm::TopologyError, so a broken invariant fails a test instead of aborting it.
#pragma once

#include <sstream>
#include <string>

#include "adm/core/error.h"

namespace adm::detail {
template <class... Args>
std::string concat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}
}  // namespace adm::detail

// The failing branch is an out-of-line cold lambda, so a check costs a compare and a
// branch on the hot path and does not inflate the caller's stack frame.
#define ADM_CHECK(cond, ...)                                                               \
  do {                                                                                     \
    if (!(cond)) [[unlikely]]                                                              \
      [&]() __attribute__((noinline, cold)) {                                              \
        ::adm::detail::throw_invalid_input(::adm::detail::concat(__VA_ARGS__));            \
      }();                                                                                 \
  } while (false)

#if defined(ADM_INTERNAL_CHECKS) && ADM_INTERNAL_CHECKS
#define ADM_ASSERT(cond, ...)                                                              \
  do {                                                                                     \
    if (!(cond)) [[unlikely]]                                                              \
      [&]() __attribute__((noinline, cold)) {                                              \
        ::adm::detail::assertion_failed(#cond, __FILE__, __LINE__,                         \
                                        ::adm::detail::concat("" __VA_OPT__(, ) __VA_ARGS__)); \
      }();                                                                                 \
  } while (false)
#else
#define ADM_ASSERT(cond, ...) \
  do {                        \
  } while (false)
#endif
