// Fast re-evaluation of a Model over a set of points [GVV §3.2]: "sample once, combine many
// times". Every vector field the model's output depends on is sampled once per point, when
// the point is inserted (the paper's sampling of the deformation fields at a model point's
// (u,v)), so evaluating a new q is one streaming pass over the samples:
//   p = p0 + sum_k q_k V_k          (the Constant and the AddVector / LinearCombination terms
//                                    before the first non-linear node: a fused GEMV-like loop)
// followed, per point, by the rest of the output's chain (RigidTransform, WeightedRotation with
// its sampled weight, further linear terms) in double precision.
//
// Points are identified by a caller-chosen 32-bit slot (e.g. a mesh vertex index, holes
// allowed). Slots can be inserted (a vertex born by a split: its samples are taken at its
// (u,v)) and erased (a vertex freed by a weld) without touching the others; an erased slot
// can be inserted again. Evaluation writes only live slots.
//
// Layout (chosen for bandwidth): slots are grouped in blocks of kLanes = 16. A block stores,
// for each column c (c = 0: the Constant's field; c = 1..n: the linear terms in chain order),
// x[16], y[16], z[16] as float32 — each an aligned 64-byte line — so a block is one contiguous
// run of 48 (n + 1) floats and a whole evaluation reads a single sequential stream (with
// software prefetch), the 16 points' accumulators in vector registers, no horizontal sums. On
// x86-64 the loop is also compiled for AVX2 and chosen at load time. Each point's arithmetic
// is p = ((p0 + c_1 V_1) + c_2 V_2) + ... in float (c_i = float(q_{k_i})), in the chain's
// order and without fused multiply-adds, whatever the lane, block, thread or instruction set:
// results are bit-identical for any thread count and any point set containing the point
// (resolution independence). Measured against Eigen's GEMV and a STREAM triad: BENCHMARKS.md.
//
// The steps after the lead run over a block's 16 points at once (in double, compiled for AVX2
// too), with the same operations on each point as for a single one. A weighted rotation whose
// angle is 0 leaves its point bit for bit (a block whose weights are all zero skips it); its
// cosine and sine are Taylor polynomials for angles within pi/4 (to the 16th and 15th power:
// a few ulps), the C library's beyond.
//
// Precision: Model::eval is the reference. Samples are float32 (relative rounding
// u = 2^-24); with n the number of linear terms in the output's chain and
// gamma_m = m u / (1 - m u), every point satisfies
//   |p - p_ref|_2 <= gamma_{n+3} (|V_0(u,v)|_2 + sum_i |q_{k_i}| |V_i(u,v)|_2)
// plus double rounding in the non-linear nodes (rotations preserve the error's norm), plus
// u |p|_2 for float output. Jacobian columns are within u |V_i|_2 (linear terms) and
// max(1, |w|) times that bound (rotation columns). Magnitudes near float's limit (3.4e38)
// are not supported (a sample beyond it is rejected).
//
// A pass over more than 32 MiB of samples writes its output around the caches (non-temporal
// stores, when out is 16-byte aligned): its first points would have left the caches before it
// ends anyway, and this saves the write-allocate reads.
//
// Memory per slot: 12 (n + 1) bytes of samples + 8 bytes per WeightedRotation (its weight,
// double) + 4 bytes (which columns hold a non-zero) + 1 byte (live flag), in whole blocks of
// 16 slots.
//
// Erasing a slot only marks it free: its samples stay (finite), and a free lane's results are
// computed with its block's but never written. The next insert into the slot overwrites them;
// a field that is exactly +0 over the inserted points (VectorField::eval_batch_within) writes
// only the slots whose column held something else, so a small field support costs little.
// Threads: eval() and the batch insert() run over OpenMP with static scheduling
// (SampledModelOptions::threads; small sets run serially with the same results).
#pragma once

#include <cstdint>
#include <new>
#include <span>
#include <vector>

#include "adm/field/model.h"

namespace adm {

namespace detail {
/// Storage for sample arrays, on 64-byte (cache line) boundaries; from 4 MiB on, the whole
/// 2 MiB pages inside a block are marked for transparent huge pages (Linux, madvise), so a
/// fresh store's growth takes a page fault per 2 MiB rather than per 4 KiB (a hint: without
/// huge pages nothing changes). The blocks are not aligned to 2 MiB: that made the streaming
/// evaluation 20 % slower (EvalLinear k = 50, measured), the arrays then sharing cache sets.
void* allocate_samples(std::size_t bytes);
void deallocate_samples(void* p, std::size_t bytes) noexcept;

/// Allocates through allocate_samples().
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <class U>
  explicit CacheLineAllocator(const CacheLineAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) { return static_cast<T*>(allocate_samples(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) noexcept { deallocate_samples(p, n * sizeof(T)); }
  friend bool operator==(const CacheLineAllocator&, const CacheLineAllocator&) noexcept { return true; }
};
}  // namespace detail

struct SampledModelOptions {
  /// Threads for eval() and the batch insert(): 0 = OpenMP's default (all cores), 1 = serial.
  int threads = 0;
};

class SampledModel {
 public:
  using Slot = std::uint32_t;
  /// Not a slot (the invalid mesh handle's index).
  static constexpr Slot kNoSlot = 0xFFFFFFFFu;
  /// Slots per block of storage.
  static constexpr std::size_t kLanes = 16;

  /// An empty set of points over a copy of model (fields are shared, not copied). Only the
  /// nodes the output depends on are sampled.
  /// \throws InvalidInput if the model has no nodes or options.threads < 0.
  explicit SampledModel(const Model& model, const SampledModelOptions& options = {});
  /// The points uv[i] in slots i = 0 .. uv.size() - 1. \throws as insert().
  SampledModel(const Model& model, std::span<const Vec2> uv, const SampledModelOptions& options = {});

  /// Samples every field at uv into slot s; storage grows to s + 1 slots if needed.
  /// \pre s != kNoSlot and is not live.
  /// \throws InvalidInput if the precondition fails, uv is not finite, a field is undefined
  ///   at uv or a sample is beyond float's range; then nothing changed.
  /// Cost: one evaluation of each sampled field (n + 1 + weights); amortised O(1) growth.
  void insert(Slot s, const Vec2& uv);
  /// insert() for each (slots[i], uv[i]): each field evaluated over chunks of the points at
  /// once (VectorField::eval_batch, the same values), the chunks in parallel for 64 points
  /// or more.
  /// \pre slots.size() == uv.size(); the slots are distinct and none is live.
  /// \throws as insert(), for the first failing i; then nothing changed.
  void insert(std::span<const Slot> slots, std::span<const Vec2> uv);
  /// Frees slot s; the other slots are untouched. Inverse of insert().
  /// \pre is_live(s). \throws InvalidInput otherwise. Cost: O(1) (the samples stay until the
  /// slot is inserted again).
  void erase(Slot s);
  /// Reserves storage for slots 0 .. slots - 1 (growth reallocates and copies otherwise).
  void reserve(std::size_t slots);

  [[nodiscard]] bool is_live(Slot s) const noexcept { return s < live_.size() && live_[s] == 1; }
  /// One past the highest slot that has storage (live or not).
  [[nodiscard]] std::size_t slot_count() const noexcept { return slot_count_; }
  /// Live slots.
  [[nodiscard]] std::size_t n_points() const noexcept { return n_live_; }
  /// Linear terms n (columns besides the Constant) sampled per point.
  [[nodiscard]] std::size_t n_terms() const noexcept { return term_k_.size(); }
  /// Bytes of storage per slot (see the layout above).
  [[nodiscard]] std::size_t bytes_per_slot() const noexcept;
  [[nodiscard]] const Model& model() const noexcept { return model_; }
  /// \throws InvalidInput if threads < 0.
  void set_threads(int threads);

  /// out[s] = F(q; uv of s) for every live slot s; other entries are not written.
  /// \pre out.size() >= slot_count(). \throws InvalidInput for a bad q (Model::check_q) or a
  ///   short out. Cost: one pass over the samples plus the non-linear nodes per live point.
  /// Thread-safe with other const calls.
  void eval(std::span<const double> q, std::span<Vec3> out) const;
  /// The same in float32 (equal to the double output rounded to float).
  void eval(std::span<const double> q, std::span<Vec3f> out) const;
  /// out[i] = the point in slot first + i for i < out.size() (the live ones; other entries are
  /// not written), bit-identical to eval()'s, in the calling thread (for callers that split
  /// the slots into ranges themselves). \pre first + out.size() <= slot_count().
  /// \throws InvalidInput for a bad q or a range past slot_count(). Cost: the blocks that
  /// overlap the range, plus the non-linear nodes per live point.
  void eval_range(std::span<const double> q, std::size_t first, std::span<Vec3> out) const;
  /// The point in slot s, bit-identical to eval()'s. \pre is_live(s).
  [[nodiscard]] Vec3 eval(std::span<const double> q, Slot s) const;
  /// The point in slot s and its Jacobian dp/dq (3 x P). \pre is_live(s).
  [[nodiscard]] Vec3 eval(std::span<const double> q, Slot s, Jacobian& jacobian) const;
  /// Every live slot's point and Jacobian at one q, serially (a fitter's batch): out[s] as
  /// eval(q, s) and jacobians[3 P s .. 3 P (s + 1)) the 3 x P Jacobian of slot s, column-major
  /// (entries of other slots are not written). \pre out.size() >= slot_count(),
  /// jacobians.size() >= 3 P slot_count() (checked: InvalidInput). Cost: one preparation of q,
  /// then per live point its samples and the non-linear nodes with their derivatives.
  void eval(std::span<const double> q, std::span<Vec3> out, std::span<double> jacobians) const;

 private:
  // One step of the output's chain after the first linear run, applied per point in double.
  struct Step {
    Model::Kind kind;                  // kLinear (a run of terms), kRigid or kWeightedRotation
    std::size_t first = 0, count = 0;  // kLinear: terms [first, first + count)
    std::size_t weight = 0;            // kWeightedRotation: index of its weight per slot
    std::vector<std::size_t> ks = {};  // as in Model::Node
    Vec3 centre = Vec3::Zero(), axis = Vec3::UnitZ();
  };
  struct Prepared;  // the q-dependent constants of one evaluation

  [[nodiscard]] std::size_t block_floats() const noexcept { return 3 * kLanes * (term_k_.size() + 1); }
  [[nodiscard]] int threads() const;
  [[nodiscard]] Prepared prepare(std::span<const double> q) const;
  void resize_slots(std::size_t slots);
  void sample(Slot s, const Vec2& uv);
  // sample() for up to kSampleChunk points, each field over all of them (its eval_batch_within,
  // the chunk's box found once).
  // \throws InvalidInput if any sample fails (without naming which: sample() again does).
  static constexpr std::size_t kSampleChunk = 128;
  void sample_chunk(std::span<const Slot> slots, std::span<const Vec2> uv);
  void clear(Slot s);
  // Per slot, bit c set when column c (the fields_, then the weight_fields_) may hold a value
  // other than +0; columns past the mask's width are not tracked (bit 0: always written).
  using Columns = std::uint32_t;
  static constexpr Columns column_bit(std::size_t c) noexcept { return c < 32 ? Columns{1} << c : Columns{0}; }
  // jacobian: nullptr, or 3 x P storage (column-major) that point() overwrites.
  [[nodiscard]] Vec3 point(const Prepared& pre, std::span<const double> q, Slot s, Eigen::Map<Jacobian>* jacobian) const;
  void finish(const Prepared& pre, std::span<const double> q, Slot s, Vec3& p, Eigen::Map<Jacobian>* jacobian) const;
  void finish_block(const Prepared& pre, std::span<const double> q, std::size_t b, double* x, double* y, double* z) const;
  void block_points(const Prepared& pre, std::span<const double> q, std::size_t b, double* x, double* y,
                    double* z) const;
  template <class Out>
  void eval_all(std::span<const double> q, std::span<Out> out) const;

  Model model_;
  SampledModelOptions options_;
  std::vector<FieldPtr> fields_;        // column c: the Constant's field (c = 0), term c - 1
  std::vector<std::size_t> term_k_;     // the parameter of each term
  std::size_t lead_ = 0;                // terms before the first non-linear node
  std::vector<Step> steps_;
  std::vector<FieldPtr> weight_fields_;
  std::vector<float, detail::CacheLineAllocator<float>> samples_;  // per block: [column][x, y, z][lane]
  std::vector<double> weights_;         // per slot: its weight_fields_.size() weights
  std::vector<Columns> written_;        // per slot of whole blocks (column_bit)
  std::vector<std::uint8_t> live_;      // per slot of whole blocks: 1 live, 0 free (2 while inserted)
  std::vector<std::uint8_t> block_live_;  // per block: its live slots
  std::size_t slot_count_ = 0;
  std::size_t n_live_ = 0;
};

}  // namespace adm
