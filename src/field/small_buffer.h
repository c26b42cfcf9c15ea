// A buffer of N elements in place, more on the heap: adm_field's evaluators keep their
// per-call scratch in it, so that the usual models cost no allocation per call. Internal (not
// installed).
#pragma once

#include <array>
#include <cstddef>
#include <vector>

namespace adm::detail {

/// resize(n) makes n elements available (their values unspecified); data() points at them.
template <class T, std::size_t N>
class SmallBuffer {
 public:
  void resize(std::size_t n) {
    n_ = n;
    if (n > N) heap_.resize(n);
  }
  [[nodiscard]] T* data() noexcept { return n_ > N ? heap_.data() : in_place_.data(); }
  [[nodiscard]] const T* data() const noexcept { return n_ > N ? heap_.data() : in_place_.data(); }
  T& operator[](std::size_t i) noexcept { return data()[i]; }
  const T& operator[](std::size_t i) const noexcept { return data()[i]; }

 private:
  std::array<T, N> in_place_;  // not initialised (no memset per call): written before read
  std::vector<T> heap_;
  std::size_t n_ = 0;
};

}  // namespace adm::detail
