#include "adm/field/sampled_model.h"

#include <omp.h>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <numeric>

#include "adm/core/check.h"
#include "rotation.h"
#include "small_buffer.h"

namespace adm {

namespace detail {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kHugeFrom = std::size_t{4} << 20;
}  // namespace

void* allocate_samples(std::size_t bytes) {
  void* p = ::operator new(bytes, std::align_val_t{64});
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (bytes >= kHugeFrom) {
    // The whole 2 MiB pages inside the block (the block itself keeps the usual alignment).
    const auto a = reinterpret_cast<std::uintptr_t>(p);
    const std::uintptr_t lo = (a + kHugePage - 1) / kHugePage * kHugePage, hi = (a + bytes) / kHugePage * kHugePage;
    if (hi > lo) (void)madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint; failing changes nothing
  }
#endif
  return p;
}

void deallocate_samples(void* p, std::size_t /*bytes*/) noexcept { ::operator delete(p, std::align_val_t{64}); }

}  // namespace detail

namespace {

constexpr std::size_t kL = SampledModel::kLanes;
constexpr std::size_t kColumn = 3 * kL;  // floats of one column in a block: x[16], y[16], z[16]
// Below these sizes a parallel region costs more than it saves (the results are the same).
constexpr std::size_t kMinParallelBlocks = 64;
constexpr std::size_t kMinParallelPoints = 64;
// A pass over more than this many bytes has evicted its first outputs from the caches before
// it ends, so it writes them around the caches instead, saving the write-allocate reads.
constexpr std::size_t kStreamingBytes = std::size_t{32} << 20;

// x86-64 with ifunc: the block loop also in an AVX2 version, chosen when the library loads.
// Without FMA contraction both versions do the same float operations.
// (Clang refuses target_clones with noinline: it has them only without.)
#if defined(__x86_64__) && defined(__clang__) && defined(__ELF__)
#define ADM_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#elif defined(__x86_64__) && defined(__GNUC__) && defined(__ELF__)
#define ADM_VECTOR_CLONES __attribute__((target_clones("avx2", "default"), noinline))
#else
#define ADM_VECTOR_CLONES
#endif

// One sequential stream is not kept at memory bandwidth by the hardware prefetchers of these
// machines (measured: 17 GB/s against 30 with this), so each column's three lines are
// prefetched this far ahead. Integer arithmetic: the address may lie past the array.
constexpr std::uintptr_t kPrefetchBytes = 8192;
inline void prefetch_column(const float* v) {
  const std::uintptr_t a = reinterpret_cast<std::uintptr_t>(v) + kPrefetchBytes;
  for (std::uintptr_t line = 0; line < 3; ++line) __builtin_prefetch(reinterpret_cast<const void*>(a + 64 * line), 0, 3);
}

// acc = p0 + sum_j c_j V_j for the 16 slots of a block. Fixed trip counts, alignment and
// restrict let the compiler keep the 48 accumulators in vector registers and stream the
// block once; the order of the operations on each element is the scalar order of
// SampledModel::point().
[[gnu::always_inline]] inline void combine_block(const float* __restrict block, const float* __restrict c,
                                                 std::size_t n, float* __restrict acc) {
  block = static_cast<const float*>(__builtin_assume_aligned(block, 64));
  acc = static_cast<float*>(__builtin_assume_aligned(acc, 64));
  prefetch_column(block);
  for (std::size_t i = 0; i < kColumn; ++i) acc[i] = block[i];
  for (std::size_t j = 0; j < n; ++j) {
    const float cj = c[j];
    const float* __restrict v = block + kColumn * (j + 1);
    prefetch_column(v);
    for (std::size_t i = 0; i < kColumn; ++i) acc[i] += cj * v[i];
  }
}

// The 16 points of acc (x[16], y[16], z[16]) as x, y, z triples.
template <class T>
[[gnu::always_inline]] inline void interleave(const float* __restrict acc, T* __restrict o) {
  for (std::size_t l = 0; l < kL; ++l) {
    o[3 * l] = acc[l];
    o[3 * l + 1] = acc[kL + l];
    o[3 * l + 2] = acc[2 * kL + l];
  }
}

// The block's lead run into acc, for the per-point steps.
ADM_VECTOR_CLONES void combine(const float* block, const float* c, std::size_t n, float* acc) {
  combine_block(block, c, n, acc);
}

// ---- the steps after the lead, over lanes ---------------------------------------------------
// Each step is written once, over N points in SoA double arrays, and used with N = 1 (a single
// point, with or without its Jacobian) and N = kL (a block, compiled for AVX2 as well): the
// same operations on each element in the same order, so the same bits, for any N, ISA and
// point set.

constexpr double kQuarterPi = 0.78539816339744830962;

// cos a and sin a: for |a| <= pi/4 their Taylor polynomials to a^16 and a^15 (truncation below
// 0.1 ulp; Horner in a^2, within a few ulps of the true values), libm's beyond. At a = 0
// exactly 1 and 0, so a zero angle is the identity.
[[gnu::always_inline]] inline void sin_cos_small(double a, double& c, double& s) {
  const double z = a * a;
  s = a + a * z *
              (-1.0 / 6 + z * (1.0 / 120 + z * (-1.0 / 5040 + z * (1.0 / 362880 + z * (-1.0 / 39916800 +
                  z * (1.0 / 6227020800 + z * (-1.0 / 1307674368000)))))));
  c = 1 + z * (-0.5 + z * (1.0 / 24 + z * (-1.0 / 720 + z * (1.0 / 40320 + z * (-1.0 / 3628800 +
          z * (1.0 / 479001600 + z * (-1.0 / 87178291200 + z * (1.0 / 20922789888000))))))));
}
template <std::size_t N>
[[gnu::always_inline]] inline void sin_cos_lanes(const double* a, double* c, double* s) {
  for (std::size_t l = 0; l < N; ++l) sin_cos_small(a[l], c[l], s[l]);
  for (std::size_t l = 0; l < N; ++l)
    if (!(std::abs(a[l]) <= kQuarterPi)) {
      c[l] = std::cos(a[l]);
      s[l] = std::sin(a[l]);
    }
}

// p += q v for a term whose samples for the N points are v[0], v[kL], v[2 kL] (x, y, z).
template <std::size_t N>
[[gnu::always_inline]] inline void linear_lanes(const float* __restrict v, double qk, double* __restrict x,
                                                double* __restrict y, double* __restrict z) {
  for (std::size_t l = 0; l < N; ++l) {
    x[l] += qk * double(v[l]);
    y[l] += qk * double(v[kL + l]);
    z[l] += qk * double(v[2 * kL + l]);
  }
}

// p = R p + t.
template <std::size_t N>
[[gnu::always_inline]] inline void rigid_lanes(const Eigen::Matrix3d& R, const Vec3& t, double* __restrict x,
                                               double* __restrict y, double* __restrict z) {
  for (std::size_t l = 0; l < N; ++l) {
    const double a = x[l], b = y[l], c = z[l];
    x[l] = R(0, 0) * a + R(0, 1) * b + R(0, 2) * c + t.x();
    y[l] = R(1, 0) * a + R(1, 1) * b + R(1, 2) * c + t.y();
    z[l] = R(2, 0) * a + R(2, 1) * b + R(2, 2) * c + t.z();
  }
}

// p = o + rotate(p - o) about the unit axis a by the angle q w (Rodrigues, as
// detail::rotate), w[l stride] the weights; a zero angle leaves p bit for bit, so a block
// whose weights are all zero is skipped whole. cs: the cosines and sines used (may be null).
template <std::size_t N>
[[gnu::always_inline]] inline void rotation_lanes(const double* __restrict w, std::size_t stride, double qk,
                                                  const Vec3& o, const Vec3& a, double* __restrict x,
                                                  double* __restrict y, double* __restrict z,
                                                  double* __restrict cs = nullptr) {
  alignas(32) double angle[N], ca[N], sa[N];
  bool any = false;
  for (std::size_t l = 0; l < N; ++l) {
    angle[l] = qk * w[l * stride];
    any |= angle[l] != 0;
  }
  if (!any) {
    if (cs) cs[0] = 1, cs[1] = 0;
    return;
  }
  sin_cos_lanes<N>(angle, ca, sa);
  const double ax = a.x(), ay = a.y(), az = a.z(), ox = o.x(), oy = o.y(), oz = o.z();
  for (std::size_t l = 0; l < N; ++l) {
    const double vx = x[l] - ox, vy = y[l] - oy, vz = z[l] - oz;
    const double c = ca[l], s = sa[l], k = 1 - c;
    const double dot = ax * vx + ay * vy + az * vz;
    const double rx = vx * c + (ay * vz - az * vy) * s + ax * dot * k;
    const double ry = vy * c + (az * vx - ax * vz) * s + ay * dot * k;
    const double rz = vz * c + (ax * vy - ay * vx) * s + az * dot * k;
    const bool turn = angle[l] != 0;
    x[l] = turn ? ox + rx : x[l];
    y[l] = turn ? oy + ry : y[l];
    z[l] = turn ? oz + rz : z[l];
  }
  if (cs) cs[0] = ca[0], cs[1] = sa[0];
}

// The lead run and a weighted rotation, the chain of a face with a jaw, in one pass over a
// block: combine_block, then rotation_lanes, without the round trip through memory between
// them (the same operations, so the same bits as the two apart).
ADM_VECTOR_CLONES void combine_rotation_block(const float* block, const float* c, std::size_t n, const double* w,
                                              std::size_t stride, double qk, const Vec3& o, const Vec3& a, double* x,
                                              double* y, double* z) {
  alignas(64) float acc[kColumn];
  combine_block(block, c, n, acc);
  for (std::size_t l = 0; l < kL; ++l) x[l] = acc[l], y[l] = acc[kL + l], z[l] = acc[2 * kL + l];
  rotation_lanes<kL>(w, stride, qk, o, a, x, y, z);
}

ADM_VECTOR_CLONES void linear_block(const float* v, double qk, double* x, double* y, double* z) {
  linear_lanes<kL>(v, qk, x, y, z);
}
ADM_VECTOR_CLONES void rigid_block(const Eigen::Matrix3d& R, const Vec3& t, double* x, double* y, double* z) {
  rigid_lanes<kL>(R, t, x, y, z);
}
ADM_VECTOR_CLONES void rotation_block(const double* w, std::size_t stride, double qk, const Vec3& o, const Vec3& a,
                                      double* x, double* y, double* z) {
  rotation_lanes<kL>(w, stride, qk, o, a, x, y, z);
}

// Stores of 16-byte chunks to out (16-byte aligned) that bypass the caches; an sfence per
// thread ends them. Without SSE2, plain stores.
#if defined(__SSE2__)
[[gnu::always_inline]] inline void stream(const float* tmp, float* out, std::size_t n) {
  for (std::size_t i = 0; i < n; i += 4) _mm_stream_ps(out + i, _mm_load_ps(tmp + i));
}
[[gnu::always_inline]] inline void stream(const double* tmp, double* out, std::size_t n) {
  for (std::size_t i = 0; i < n; i += 2) _mm_stream_pd(out + i, _mm_load_pd(tmp + i));
}
void stream_fence() { _mm_sfence(); }
#else
template <class T>
void stream(const T* tmp, T* out, std::size_t n) {
  std::copy_n(tmp, n, out);
}
void stream_fence() {}
#endif

// A block without further steps, all 16 slots live: straight to the output's triples,
// through the caches or around them.
template <class T>
[[gnu::always_inline]] inline void combine_to_block(const float* block, const float* c, std::size_t n, T* out,
                                                    bool streaming) {
  alignas(64) float acc[kColumn];
  combine_block(block, c, n, acc);
  if (!streaming) {
    interleave(acc, out);
    return;
  }
  alignas(64) T tmp[kColumn];
  interleave(acc, tmp);
  stream(tmp, out, kColumn);
}
ADM_VECTOR_CLONES void combine_to(const float* block, const float* c, std::size_t n, float* out, bool streaming) {
  combine_to_block(block, c, n, out, streaming);
}
ADM_VECTOR_CLONES void combine_to(const float* block, const float* c, std::size_t n, double* out, bool streaming) {
  combine_to_block(block, c, n, out, streaming);
}

// f(i) for i in [0, n): over OpenMP's static schedule when threads > 1, else a plain loop
// (no parallel region at all, which matters for single inserts).
template <class F>
void for_each_index(std::size_t n, int threads, const F& f) {
  if (threads > 1) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) f(i);
  } else {
    for (std::size_t i = 0; i < n; ++i) f(i);
  }
}

// f(begin, end) once per thread over contiguous, balanced ranges of [0, n) (OpenMP's static
// schedule, made explicit so each thread can end its own work).
template <class F>
void for_each_range(std::size_t n, int threads, const F& f) {
  if (threads > 1) {
#pragma omp parallel num_threads(threads)
    {
      const auto t = static_cast<std::size_t>(omp_get_thread_num());
      const auto nt = static_cast<std::size_t>(omp_get_num_threads());
      f(n * t / nt, n * (t + 1) / nt);
    }
  } else {
    f(0, n);
  }
}

void store(Vec3& out, const Vec3& p) { out = p; }
void store(Vec3f& out, const Vec3& p) { out = p.cast<float>(); }

// The coordinates of consecutive points (Eigen's fixed vectors are packed arrays).
static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(Vec3f) == 3 * sizeof(float));
double* coordinates(Vec3* p) { return p->data(); }
float* coordinates(Vec3f* p) { return p->data(); }

}  // namespace

// In place: a Prepared costs no allocation for the usual models (eval_range is called per
// range, thousands of times per frame by the contour criterion).
struct SampledModel::Prepared {
  detail::SmallBuffer<float, 64> c;                  // float(q_k) of the lead terms
  detail::SmallBuffer<Eigen::Matrix3d, 4> rotation;  // per step: R of a kRigid step
};


SampledModel::SampledModel(const Model& model, const SampledModelOptions& options) : model_(model) {
  ADM_CHECK(model_.n_nodes() > 0, "sampled model: the model has no nodes");
  set_threads(options.threads);
  // The output's chain: every node has one input, down to a Constant.
  const std::vector<Model::Node>& nodes = model_.nodes();
  std::vector<Model::NodeId> chain;
  for (Model::NodeId i = model_.output();; i = nodes[i].input) {
    chain.push_back(i);
    if (nodes[i].kind == Model::Kind::kConstant) break;
  }
  std::reverse(chain.begin(), chain.end());
  fields_.push_back(nodes[chain[0]].fields[0]);
  for (std::size_t c = 1; c < chain.size(); ++c) {
    const Model::Node& n = nodes[chain[c]];
    switch (n.kind) {
      case Model::Kind::kConstant: break;  // only first in a chain
      case Model::Kind::kAddVector:
      case Model::Kind::kLinear:
        for (std::size_t m = 0; m < n.ks.size(); ++m) {
          if (steps_.empty()) {
            ++lead_;
          } else {
            if (steps_.back().kind != Model::Kind::kLinear) steps_.push_back({.kind = Model::Kind::kLinear, .first = term_k_.size()});
            ++steps_.back().count;
          }
          fields_.push_back(n.fields[m]);
          term_k_.push_back(n.ks[m]);
        }
        break;
      case Model::Kind::kRigid:
        steps_.push_back({.kind = Model::Kind::kRigid, .ks = n.ks});
        break;
      case Model::Kind::kWeightedRotation:
        steps_.push_back({.kind = Model::Kind::kWeightedRotation,
                          .weight = weight_fields_.size(),
                          .ks = n.ks,
                          .centre = n.centre,
                          .axis = n.axis});
        weight_fields_.push_back(n.fields[0]);
        break;
    }
  }
}

SampledModel::SampledModel(const Model& model, std::span<const Vec2> uv, const SampledModelOptions& options)
    : SampledModel(model, options) {
  std::vector<Slot> slots(uv.size());
  std::iota(slots.begin(), slots.end(), Slot{0});
  reserve(uv.size());
  insert(slots, uv);
}

void SampledModel::set_threads(int threads) {
  ADM_CHECK(threads >= 0, "sampled model: ", threads, " threads (0 = all cores, 1 = serial)");
  options_.threads = threads;
}

int SampledModel::threads() const { return options_.threads > 0 ? options_.threads : omp_get_max_threads(); }

std::size_t SampledModel::bytes_per_slot() const noexcept {
  return 3 * sizeof(float) * fields_.size() + sizeof(double) * weight_fields_.size() + sizeof(Columns) + 1;
}

void SampledModel::reserve(std::size_t slots) {
  const std::size_t blocks = (slots + kL - 1) / kL;
  samples_.reserve(blocks * block_floats());
  weights_.reserve(blocks * kL * weight_fields_.size());
  written_.reserve(blocks * kL);
  live_.reserve(blocks * kL);
  block_live_.reserve(blocks);
}

void SampledModel::resize_slots(std::size_t slots) {
  const std::size_t blocks = (slots + kL - 1) / kL;
  samples_.resize(blocks * block_floats());
  weights_.resize(blocks * kL * weight_fields_.size());
  written_.resize(blocks * kL);  // new storage is zero: no column written
  live_.resize(blocks * kL);
  block_live_.resize(blocks);
  slot_count_ = slots;
}

void SampledModel::sample(Slot s, const Vec2& uv) {
  float* lane = samples_.data() + s / kL * block_floats() + s % kL;
  for (std::size_t c = 0; c < fields_.size(); ++c) {
    const Vec3 v = fields_[c]->eval(uv);
    for (std::size_t a = 0; a < 3; ++a) {
      const auto f = static_cast<float>(v[static_cast<Eigen::Index>(a)]);
      ADM_CHECK(std::isfinite(f), "sampled model: field ", c, " at (u,v) = (", uv.x(), ", ", uv.y(), ") is ",
                v.transpose(), ", not finite in float");
      lane[c * kColumn + a * kL] = f;
    }
  }
  const std::size_t nw = weight_fields_.size();
  for (std::size_t w = 0; w < nw; ++w) {
    const double x = weight_fields_[w]->eval(uv).x();
    ADM_CHECK(std::isfinite(x), "sampled model: a rotation weight at (u,v) = (", uv.x(), ", ", uv.y(), ") is not finite");
    weights_[s * nw + w] = x;
  }
  written_[s] = ~Columns{0};  // conservatively: every column may hold a non-zero
}

void SampledModel::sample_chunk(std::span<const Slot> slots, std::span<const Vec2> uv) {
  const std::size_t n = slots.size();
  std::array<Vec3, kSampleChunk> v;
  const std::span<Vec3> values(v.data(), n);
  std::array<std::size_t, kSampleChunk> lane;  // each point's first float in samples_
  const std::size_t bf = block_floats();
  for (std::size_t i = 0; i < n; ++i) lane[i] = slots[i] / kL * bf + slots[i] % kL;
  bool finite = true;
  const UVBounds box = bounds_of(uv);  // once for all the fields
  float* const data = samples_.data();
  Columns* const written = written_.data();
  for (std::size_t c = 0; c < fields_.size(); ++c) {
    const Columns bit = column_bit(c);
    if (fields_[c]->eval_batch_within(uv, values, box)) {
      // +0 everywhere: only the slots whose column may hold something else are written.
      for (std::size_t i = 0; i < n; ++i)
        if (bit == 0 || (written[slots[i]] & bit) != 0) {
          float* p = data + lane[i] + c * kColumn;
          p[0] = p[kL] = p[2 * kL] = 0.0f;
          written[slots[i]] &= ~bit;
        }
      continue;
    }
    for (std::size_t i = 0; i < n; ++i) {
      float* p = data + lane[i] + c * kColumn;
      const auto x = static_cast<float>(values[i].x()), y = static_cast<float>(values[i].y()),
                 z = static_cast<float>(values[i].z());
      finite &= std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
      p[0] = x;
      p[kL] = y;
      p[2 * kL] = z;
      written[slots[i]] |= bit;
    }
  }
  const std::size_t nw = weight_fields_.size();
  for (std::size_t w = 0; w < nw; ++w) {
    const Columns bit = column_bit(fields_.size() + w);
    const bool zero = weight_fields_[w]->eval_batch_within(uv, values, box);
    for (std::size_t i = 0; i < n; ++i) {
      if (zero && bit != 0 && (written[slots[i]] & bit) == 0) continue;
      finite &= std::isfinite(values[i].x());
      weights_[slots[i] * nw + w] = values[i].x();
      if (zero) written[slots[i]] &= ~bit;
      else written[slots[i]] |= bit;
    }
  }
  // The point-by-point path names the culprit.
  ADM_CHECK(finite, "sampled model: a sample is not finite in float");
}
void SampledModel::clear(Slot s) {
  float* lane = samples_.data() + s / kL * block_floats() + s % kL;
  for (std::size_t i = 0; i < 3 * fields_.size(); ++i) lane[i * kL] = 0;
  const std::size_t nw = weight_fields_.size();
  std::fill_n(weights_.begin() + static_cast<std::ptrdiff_t>(s * nw), nw, 0.0);
  written_[s] = 0;
}

void SampledModel::insert(Slot s, const Vec2& uv) { insert(std::span<const Slot>(&s, 1), std::span<const Vec2>(&uv, 1)); }

void SampledModel::insert(std::span<const Slot> slots, std::span<const Vec2> uv) {
  ADM_CHECK(slots.size() == uv.size(), "sampled model: ", slots.size(), " slots for ", uv.size(), " points");
  const std::size_t old_count = slot_count_;
  std::size_t count = old_count;
  for (std::size_t i = 0; i < slots.size(); ++i) {
    ADM_CHECK(slots[i] != kNoSlot, "sampled model: point ", i, " has no slot (kNoSlot)");
    ADM_CHECK(std::isfinite(uv[i].x()) && std::isfinite(uv[i].y()), "sampled model: slot ", slots[i],
              " has a non-finite (u,v) = (", uv[i].x(), ", ", uv[i].y(), ")");
    count = std::max(count, std::size_t{slots[i]} + 1);
  }
  resize_slots(count);
  // Mark the slots as being inserted; one already live or given twice undoes everything.
  for (std::size_t i = 0; i < slots.size(); ++i) {
    std::uint8_t& mark = live_[slots[i]];
    if (mark != 0) {
      const bool twice = mark == 2;
      for (std::size_t j = 0; j < i; ++j) live_[slots[j]] = 0;
      resize_slots(old_count);
      detail::throw_invalid_input(twice ? detail::concat("sampled model: slot ", slots[i], " is given twice")
                                        : detail::concat("sampled model: slot ", slots[i], " is already live"));
    }
    mark = 2;
  }
  std::size_t failed = slots.size();
  std::exception_ptr error;
  // Chunks of points, each field evaluated over a whole chunk (VectorField::eval_batch, the
  // same values as eval()); a chunk that throws is sampled again point by point, so the error
  // is the first failing point's, as one point at a time would give.
  const std::size_t n_chunks = (slots.size() + kSampleChunk - 1) / kSampleChunk;
  for_each_index(n_chunks, slots.size() >= kMinParallelPoints && n_chunks > 1 ? threads() : 1, [&](std::size_t c) {
    const std::size_t i0 = c * kSampleChunk, i1 = std::min(slots.size(), i0 + kSampleChunk);
    try {
      sample_chunk(slots.subspan(i0, i1 - i0), uv.subspan(i0, i1 - i0));
    } catch (...) {
      for (std::size_t i = i0; i < i1; ++i) {
        try {
          sample(slots[i], uv[i]);
        } catch (...) {
#pragma omp critical(adm_sampled_model_insert)
          if (i < failed) {
            failed = i;
            error = std::current_exception();
          }
          break;
        }
      }
    }
  });
  if (error) {
    for (Slot s : slots) {
      clear(s);
      live_[s] = 0;
    }
    resize_slots(old_count);
    std::rethrow_exception(error);
  }
  for (Slot s : slots) {
    live_[s] = 1;
    ++block_live_[s / kL];
  }
  n_live_ += slots.size();
}

void SampledModel::erase(Slot s) {
  ADM_CHECK(is_live(s), "sampled model: slot ", s, " is not live");
  // The samples stay (finite, as checked at insert): the next insert into s overwrites them,
  // and a free lane's results are never written out.
  live_[s] = 0;
  --block_live_[s / kL];
  --n_live_;
}

SampledModel::Prepared SampledModel::prepare(std::span<const double> q) const {
  model_.check_q(q);
  Prepared pre;
  pre.c.resize(lead_);
  for (std::size_t j = 0; j < lead_; ++j) pre.c[j] = static_cast<float>(q[term_k_[j]]);
  pre.rotation.resize(steps_.size());
  for (std::size_t i = 0; i < steps_.size(); ++i)
    if (steps_[i].kind == Model::Kind::kRigid) {
      const std::vector<std::size_t>& ks = steps_[i].ks;
      pre.rotation[i] = detail::rot_z(q[ks[2]]) * detail::rot_y(q[ks[1]]) * detail::rot_x(q[ks[0]]);
    }
  return pre;
}

// The steps after the lead for one point, in double, by the lane kernels (so bit for bit as a
// block's), with the Jacobian's columns carried along when J is given.
void SampledModel::finish(const Prepared& pre, std::span<const double> q, Slot s, Vec3& p,
                          Eigen::Map<Jacobian>* J) const {
  const float* lane = samples_.data() + s / kL * block_floats() + s % kL;
  const auto col = [](std::size_t k) { return static_cast<Eigen::Index>(k); };
  double* x = p.data();
  for (std::size_t i = 0; i < steps_.size(); ++i) {
    const Step& st = steps_[i];
    switch (st.kind) {
      case Model::Kind::kConstant:
      case Model::Kind::kAddVector: break;  // not used as steps
      case Model::Kind::kLinear:
        for (std::size_t t = st.first; t < st.first + st.count; ++t) {
          const float* v = lane + (t + 1) * kColumn;
          linear_lanes<1>(v, q[term_k_[t]], x, x + 1, x + 2);
          if (J) J->col(col(term_k_[t])) += Vec3(v[0], v[kL], v[2 * kL]);
        }
        break;
      case Model::Kind::kRigid: {
        const Eigen::Matrix3d& R = pre.rotation[i];
        const Vec3 in = p;
        rigid_lanes<1>(R, Vec3(q[st.ks[3]], q[st.ks[4]], q[st.ks[5]]), x, x + 1, x + 2);
        if (J) {
          const double rx = q[st.ks[0]], ry = q[st.ks[1]], rz = q[st.ks[2]];
          *J = R * *J;
          J->col(col(st.ks[0])) += detail::rot_z(rz) * detail::rot_y(ry) * detail::drot_x(rx) * in;
          J->col(col(st.ks[1])) += detail::rot_z(rz) * detail::drot_y(ry) * detail::rot_x(rx) * in;
          J->col(col(st.ks[2])) += detail::drot_z(rz) * detail::rot_y(ry) * detail::rot_x(rx) * in;
          for (std::size_t a = 0; a < 3; ++a) (*J)(static_cast<Eigen::Index>(a), col(st.ks[3 + a])) += 1;
        }
        break;
      }
      case Model::Kind::kWeightedRotation: {
        const double w = weights_[s * weight_fields_.size() + st.weight];
        const double angle = q[st.ks[0]] * w;
        double cs[2];
        rotation_lanes<1>(&w, 1, q[st.ks[0]], st.centre, st.axis, x, x + 1, x + 2, cs);
        const double ca = cs[0], sa = cs[1];
        // The Jacobian's columns rotated alike (by the rotation's matrix; not at all where the
        // angle is 0, which leaves the point bit for bit), plus the angle's own column.
        if (J && angle != 0) {
          const Vec3& a = st.axis;
          Eigen::Matrix3d Rw = (1 - ca) * a * a.transpose();
          Rw.diagonal().array() += ca;
          Rw(0, 1) -= sa * a.z(), Rw(0, 2) += sa * a.y();
          Rw(1, 0) += sa * a.z(), Rw(1, 2) -= sa * a.x();
          Rw(2, 0) -= sa * a.y(), Rw(2, 1) += sa * a.x();
          for (Eigen::Index c = 0; c < J->cols(); ++c) {
            const Vec3 v = J->col(c);
            J->col(c) = Rw * v;
          }
        }
        if (J && w != 0) J->col(col(st.ks[0])) += w * st.axis.cross(p - st.centre);
        break;
      }
    }
  }
}

// The steps after the lead for the 16 lanes of block b (x, y, z: SoA double), as finish()
// does for each.
void SampledModel::finish_block(const Prepared& pre, std::span<const double> q, std::size_t b, double* x, double* y,
                                double* z) const {
  const float* block = samples_.data() + b * block_floats();
  const std::size_t nw = weight_fields_.size();
  for (std::size_t i = 0; i < steps_.size(); ++i) {
    const Step& st = steps_[i];
    switch (st.kind) {
      case Model::Kind::kConstant:
      case Model::Kind::kAddVector: break;  // not used as steps
      case Model::Kind::kLinear:
        for (std::size_t t = st.first; t < st.first + st.count; ++t)
          linear_block(block + (t + 1) * kColumn, q[term_k_[t]], x, y, z);
        break;
      case Model::Kind::kRigid:
        rigid_block(pre.rotation[i], Vec3(q[st.ks[3]], q[st.ks[4]], q[st.ks[5]]), x, y, z);
        break;
      case Model::Kind::kWeightedRotation:
        rotation_block(weights_.data() + b * kL * nw + st.weight, nw, q[st.ks[0]], st.centre, st.axis, x, y, z);
        break;
    }
  }
}

// One slot through the scalar form of combine(): the same float operations in the same
// order, so the result is bit-identical to eval()'s.
Vec3 SampledModel::point(const Prepared& pre, std::span<const double> q, Slot s, Eigen::Map<Jacobian>* J) const {
  ADM_CHECK(is_live(s), "sampled model: slot ", s, " is not live");
  const float* lane = samples_.data() + s / kL * block_floats() + s % kL;
  float x = lane[0], y = lane[kL], z = lane[2 * kL];
  if (J) J->setZero();
  for (std::size_t j = 0; j < lead_; ++j) {
    const float* v = lane + (j + 1) * kColumn;
    x += pre.c[j] * v[0];
    y += pre.c[j] * v[kL];
    z += pre.c[j] * v[2 * kL];
    if (J) {
      double* col = J->data() + 3 * term_k_[j];
      col[0] += v[0];
      col[1] += v[kL];
      col[2] += v[2 * kL];
    }
  }
  Vec3 p(x, y, z);
  finish(pre, q, s, p, J);
  return p;
}

Vec3 SampledModel::eval(std::span<const double> q, Slot s) const { return point(prepare(q), q, s, nullptr); }

Vec3 SampledModel::eval(std::span<const double> q, Slot s, Jacobian& jacobian) const {
  const Prepared pre = prepare(q);
  ADM_CHECK(is_live(s), "sampled model: slot ", s, " is not live");  // before jacobian changes
  jacobian.resize(3, static_cast<Eigen::Index>(q.size()));
  Eigen::Map<Jacobian> J(jacobian.data(), 3, jacobian.cols());
  return point(pre, q, s, &J);
}

void SampledModel::eval(std::span<const double> q, std::span<Vec3> out, std::span<double> jacobians) const {
  const Prepared pre = prepare(q);
  const std::size_t n = 3 * q.size();
  ADM_CHECK(out.size() >= slot_count_ && jacobians.size() >= n * slot_count_, "sampled model: room for ", out.size(),
            " points and ", jacobians.size(), " Jacobian entries; ", slot_count_, " slots need ", slot_count_, " and ",
            n * slot_count_);
  for (Slot s = 0; s < slot_count_; ++s) {
    if (!is_live(s)) continue;
    Eigen::Map<Jacobian> J(jacobians.data() + n * s, 3, static_cast<Eigen::Index>(q.size()));
    out[s] = point(pre, q, s, &J);
  }
}

// The 16 lanes of block b through the lead and the steps, into x, y, z (free lanes hold
// whatever their zero samples give).
void SampledModel::block_points(const Prepared& pre, std::span<const double> q, std::size_t b, double* x, double* y,
                                double* z) const {
  if (steps_.size() == 1 && steps_[0].kind == Model::Kind::kWeightedRotation) {
    const Step& st = steps_[0];
    const std::size_t nw = weight_fields_.size();
    combine_rotation_block(samples_.data() + b * block_floats(), pre.c.data(), lead_,
                           weights_.data() + b * kL * nw + st.weight, nw, q[st.ks[0]], st.centre, st.axis, x, y, z);
    return;
  }
  alignas(64) float acc[kColumn];
  combine(samples_.data() + b * block_floats(), pre.c.data(), lead_, acc);
  for (std::size_t l = 0; l < kL; ++l) x[l] = acc[l], y[l] = acc[kL + l], z[l] = acc[2 * kL + l];
  if (!steps_.empty()) finish_block(pre, q, b, x, y, z);
}

template <class Out>
void SampledModel::eval_all(std::span<const double> q, std::span<Out> out) const {
  const Prepared pre = prepare(q);
  ADM_CHECK(out.size() >= slot_count_, "sampled model: room for ", out.size(), " points, ", slot_count_, " slots");
  const std::size_t stride = block_floats();
  const std::size_t blocks = block_live_.size();
  const bool linear = steps_.empty();
  if (blocks == 0) return;
  auto* const triples = coordinates(out.data());
  const bool streaming = blocks * stride * sizeof(float) > kStreamingBytes &&
                         reinterpret_cast<std::uintptr_t>(triples) % 16 == 0;
  for_each_range(blocks, blocks >= kMinParallelBlocks ? threads() : 1, [&](std::size_t begin, std::size_t end) {
    for (std::size_t b = begin; b < end; ++b) {
      if (block_live_[b] == 0) continue;
      const float* block = samples_.data() + b * stride;
      if (linear && block_live_[b] == kL) {
        combine_to(block, pre.c.data(), lead_, triples + 3 * b * kL, streaming);
        continue;
      }
      alignas(64) double x[kL], y[kL], z[kL];
      block_points(pre, q, b, x, y, z);
      for (std::size_t l = 0; l < kL; ++l) {
        const std::size_t s = b * kL + l;
        if (live_[s] == 1) store(out[s], Vec3(x[l], y[l], z[l]));
      }
    }
    if (streaming) stream_fence();
  });
}

void SampledModel::eval(std::span<const double> q, std::span<Vec3> out) const { eval_all(q, out); }

void SampledModel::eval_range(std::span<const double> q, std::size_t first, std::span<Vec3> out) const {
  const Prepared pre = prepare(q);
  ADM_CHECK(first + out.size() <= slot_count_, "sampled model: slots [", first, ", ", first + out.size(),
            ") are past the ", slot_count_, " slots");
  if (out.empty()) return;
  const std::size_t stride = block_floats();
  const std::size_t last = first + out.size();
  // A block the range covers whole runs its steps over all 16 lanes at once; the ends of the
  // range, lane by lane (the same kernels, so the same bits).
  for (std::size_t b = first / kL; b * kL < last; ++b) {
    if (block_live_[b] == 0) continue;
    const std::size_t l0 = std::max(first, b * kL) - b * kL, l1 = std::min(last, (b + 1) * kL) - b * kL;
    if (l0 == 0 && l1 == kL) {
      alignas(64) double x[kL], y[kL], z[kL];
      block_points(pre, q, b, x, y, z);
      for (std::size_t l = 0; l < kL; ++l)
        if (live_[b * kL + l] == 1) out[b * kL + l - first] = Vec3(x[l], y[l], z[l]);
      continue;
    }
    alignas(64) float acc[kColumn];
    combine(samples_.data() + b * stride, pre.c.data(), lead_, acc);
    for (std::size_t l = l0; l < l1; ++l) {
      const std::size_t s = b * kL + l;
      if (live_[s] != 1) continue;
      Vec3 p(acc[l], acc[kL + l], acc[2 * kL + l]);
      if (!steps_.empty()) finish(pre, q, static_cast<Slot>(s), p, nullptr);
      out[s - first] = p;
    }
  }
}

void SampledModel::eval(std::span<const double> q, std::span<Vec3f> out) const { eval_all(q, out); }

}  // namespace adm
