// AVX2 in adm::field's own code: the kernels are compiled with __attribute__((target("avx2")))
// and chosen at run time by has_avx2(), so the library runs on any x86-64 (and builds elsewhere
// without them). Only adm_field's sources include this (it is not installed).
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define ADM_FIELD_AVX2 1
#include <immintrin.h>

namespace adm::detail {

/// Whether this CPU runs AVX2 (asked once).
inline bool has_avx2() {
  static const bool yes = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return yes;
}

}  // namespace adm::detail
#endif
