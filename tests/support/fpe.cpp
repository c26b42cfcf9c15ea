// With internal checks on (debug and sanitizer builds), tests trap floating-point
// exceptions so a NaN or an overflow fails loudly where it happens.
#include <cfenv>

#include <gtest/gtest.h>

namespace {
#if defined(ADM_INTERNAL_CHECKS) && ADM_INTERNAL_CHECKS && defined(__GLIBC__)
class TrapFloatingPointExceptions : public ::testing::Environment {
 public:
  void SetUp() override { feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW); }
};
const auto* const kTrap = ::testing::AddGlobalTestEnvironment(new TrapFloatingPointExceptions);
#endif
}  // namespace
