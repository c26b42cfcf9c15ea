// adm::BucketMaxQueue — the priority queue of the adaptation fronts: a drop-in replacement
// for IndexedMaxHeap with the same extraction order (largest key first, ties broken by the
// smaller id), built for the access pattern of adaptive refinement, where almost every new
// key is far below the current maximum (a child edge's error is a fraction of its parent's).
//
// Structure (a bucket queue as in ROAM [ROAMq], made exact):
//  * keys are cut into kBuckets buckets by their leading bits, order-preserving (sign,
//    exponent and 3 mantissa bits: 8 buckets per octave), so bucket order is key order;
//  * the highest bucket is taken out whole and sorted into extraction order (the "run"); an
//    entry inserted later at or above that bucket goes into a small binary heap ("hot"), an
//    entry of a lower bucket is appended to that bucket's chunk list, unordered, in O(1);
//    the top is the better of the run's head and the hot heap's;
//  * when both run dry, the highest non-empty bucket becomes the next run, sorted in
//    O(n log n) for its n entries;
//  * each id's current key is kept in a per-id array, which gives membership and makes
//    removal and re-keying lazy: the superseded entry stays where it is and is dropped when
//    it reaches the head of the run or of the hot heap, or when its bucket becomes the run
//    (or at a compaction, which runs when stale entries outnumber live ones by a quarter,
//    so memory stays O(live ids)).
// top() therefore always shows a present id with its current key.
//
// Because the run is sorted, what pop() will return next is known ahead of time (upcoming(),
// exact unless a later insert outranks it): the adaptation loop uses that to start loading
// the neighbourhoods of the next refinements while it performs the current one.
//
// Cost: insert O(1) below the hot heap, O(log hot) into it; remove O(1); top/pop amortised
// O(log run) for sorting plus O(log hot). Memory: 4 bytes per id (the key array)
// plus 8 bytes per entry, in 1 KiB chunks allocated 512 KiB at a time (growth never copies
// or doubles; at most one partly used block).
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "adm/core/check.h"

namespace adm {

class BucketMaxQueue {
 public:
  struct Entry {
    float key;
    std::uint32_t id;
  };

  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  /// Number of ids present.
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  /// Entries held, superseded ones included (at most 1.25 size() + 4096).
  [[nodiscard]] std::size_t entries() const noexcept { return entries_; }
  [[nodiscard]] bool contains(std::uint32_t id) const noexcept {
    return id < key_.size() && std::bit_cast<std::uint32_t>(key_[id]) != kAbsentBits;
  }
  /// The current key of id. \pre contains(id).
  [[nodiscard]] float key(std::uint32_t id) const {
    ADM_ASSERT(contains(id));
    return key_[id];
  }

  /// Storage for ids [0, ids) and about `entries` entries, so that growth to them never
  /// reallocates.
  void reserve(std::size_t ids, std::size_t entries) {
    key_.reserve(ids);
    chunk_next_.reserve(entries / kChunk + 1);
  }
  /// Removes every id (keeps the storage).
  void clear() {
    std::fill(key_.begin(), key_.end(), kAbsent);
    hot_.clear();
    run_.clear();
    run_pos_ = 0;
    for (std::size_t w = 0; w < kWords; ++w)
      while (nonempty_[w] != 0) {
        const auto b = static_cast<std::uint32_t>(w * 64 + 63 - std::size_t(std::countl_zero(nonempty_[w])));
        free_bucket(b);
      }
    summary_ = 0;
    floor_ = kBuckets;
    size_ = 0;
    entries_ = 0;
  }

  /// Gives every present id the key key_of(id) (ids are visited in increasing order), as
  /// removing them all and inserting them again would, without the caller having to know
  /// which ids are present.
  template <class KeyOf>
  void rekey_all(KeyOf&& key_of) {
    std::vector<std::uint32_t> ids;
    ids.reserve(size_);
    for (std::size_t i = 0; i < key_.size(); ++i)
      if (std::bit_cast<std::uint32_t>(key_[i]) != kAbsentBits) ids.push_back(static_cast<std::uint32_t>(i));
    clear();
    for (const std::uint32_t id : ids) insert(id, key_of(id));
  }

  /// Inserts id with key, or changes the key of a present id. \pre key is not NaN.
  void insert(std::uint32_t id, float key) {
    ADM_ASSERT(!std::isnan(key));
    ADM_ASSERT(id != std::numeric_limits<std::uint32_t>::max());
    key += 0.0f;  // -0 becomes +0: equal keys must fall in one bucket
    if (id >= key_.size()) key_.resize(std::size_t(id) + 1, kAbsent);
    if (!contains(id)) ++size_;
    else if (std::bit_cast<std::uint32_t>(key_[id]) == std::bit_cast<std::uint32_t>(key)) return;  // unchanged
    key_[id] = key;
    push_entry({key, id});
    if (entries_ > size_ + size_ / 4 + kCompactSlack) compact();
  }
  /// Removes id if present (its entries are dropped lazily).
  void remove(std::uint32_t id) noexcept {
    if (!contains(id)) return;
    key_[id] = kAbsent;
    --size_;
  }
  /// The present id with the largest key (the smaller id among equal keys).
  /// \pre !empty(). Drops stale entries on its way, hence not const.
  [[nodiscard]] Entry top() {
    ADM_ASSERT(!empty());
    for (;;) {
      while (run_pos_ < run_.size() && !is_current(run_[run_pos_])) {
        ++run_pos_;
        --entries_;
      }
      while (!hot_.empty() && !is_current(hot_.front())) pop_hot();
      const bool have_run = run_pos_ < run_.size();
      if (!have_run && hot_.empty()) {
        refill();
        continue;  // the bucket may have held only stale entries
      }
      top_in_run_ = have_run && (hot_.empty() || above(run_[run_pos_], hot_.front()));
      return top_in_run_ ? run_[run_pos_] : hot_.front();
    }
  }
  Entry pop() {
    const Entry e = top();
    remove(e.id);
    if (top_in_run_) {
      ++run_pos_;
      --entries_;
    } else {
      pop_hot();
    }
    return e;
  }
  /// The entries pop() returns after the last top(), in order, as far as they are known now:
  /// exact unless a key inserted later outranks them, and possibly stale (superseded or
  /// removed since). For prefetching only: never a substitute for top().
  [[nodiscard]] std::span<const Entry> upcoming() const noexcept {
    const std::size_t from = std::min(run_pos_ + (top_in_run_ ? 1 : 0), run_.size());
    return {run_.data() + from, run_.size() - from};
  }
  /// Starts loading id's key (the first thing top() reads of an entry). No effect on results.
  void prefetch(std::uint32_t id) const noexcept {
    if (id < key_.size()) __builtin_prefetch(key_.data() + id);
  }

  /// Heap bytes held.
  [[nodiscard]] std::size_t bytes() const noexcept {
    return key_.capacity() * sizeof(float) + (hot_.capacity() + run_.capacity()) * sizeof(Entry) +
           blocks_.size() * kChunksPerBlock * kChunk * sizeof(Entry) + blocks_.capacity() * sizeof(blocks_[0]) +
           (chunk_next_.capacity() + free_chunks_.capacity() + head_.capacity() + fill_.capacity()) * sizeof(std::uint32_t) +
           sizeof(BucketMaxQueue);
  }

 private:
  static constexpr std::uint32_t kBucketBits = 12;  // sign + 8 exponent + 3 mantissa bits
  static constexpr std::uint32_t kBuckets = 1u << kBucketBits;
  static constexpr std::size_t kWords = kBuckets / 64;
  static_assert(kWords == 64, "the summary word has one bit per bitmap word");
  static constexpr std::uint32_t kChunk = 128;  // entries per chunk (1 KiB)
  static constexpr std::uint32_t kChunksPerBlock = 512;
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  static constexpr std::size_t kCompactSlack = 4096;
  static constexpr std::uint32_t kAbsentBits = 0x7FC0DEADu;  // a NaN no key can be
  static constexpr float kAbsent = std::bit_cast<float>(kAbsentBits);
  static constexpr float kSeen = std::bit_cast<float>(0x7FC0BEEFu);  // compact()'s mark

  static bool above(const Entry& a, const Entry& b) noexcept {
    return a.key > b.key || (a.key == b.key && a.id < b.id);
  }
  struct Below {  // the std:: heap algorithms build max-heaps of "less"
    bool operator()(const Entry& a, const Entry& b) const noexcept { return above(b, a); }
  };
  static std::uint32_t bucket(float key) noexcept {
    const auto u = std::bit_cast<std::uint32_t>(key);
    const std::uint32_t ordered = (u & 0x80000000u) != 0 ? ~u : (u | 0x80000000u);
    return ordered >> (32 - kBucketBits);
  }
  [[nodiscard]] bool is_current(const Entry& e) const noexcept {
    return std::bit_cast<std::uint32_t>(key_[e.id]) == std::bit_cast<std::uint32_t>(e.key);
  }

  void push_entry(const Entry& e) {
    ++entries_;
    const std::uint32_t b = bucket(e.key);
    if (b >= floor_) {
      hot_.push_back(e);
      std::push_heap(hot_.begin(), hot_.end(), Below{});
      return;
    }
    if (head_.empty()) {
      head_.assign(kBuckets, kNone);
      fill_.assign(kBuckets, 0);
    }
    if (head_[b] == kNone || fill_[b] == kChunk) {
      const std::uint32_t c = new_chunk();
      chunk_next_[c] = head_[b];
      if (head_[b] == kNone) mark(b);
      head_[b] = c;
      fill_[b] = 0;
    }
    chunk(head_[b])[fill_[b]++] = e;
  }
  void pop_hot() {
    std::pop_heap(hot_.begin(), hot_.end(), Below{});
    hot_.pop_back();
    --entries_;
  }
  /// Makes the highest non-empty bucket the run (both run and hot heap being empty): its
  /// current entries, sorted into extraction order.
  void refill() {
    ADM_ASSERT(hot_.empty() && run_pos_ == run_.size() && summary_ != 0);
    const auto w = std::size_t(63 - std::countl_zero(summary_));
    const auto b = static_cast<std::uint32_t>(w * 64 + 63 - std::size_t(std::countl_zero(nonempty_[w])));
    run_.clear();
    run_pos_ = 0;
    for (std::uint32_t c = head_[b], n = fill_[b]; c != kNone; c = chunk_next_[c], n = kChunk) {
      const Entry* entries = chunk(c);
      for (std::uint32_t i = 0; i < n; ++i)
        if (is_current(entries[i])) run_.push_back(entries[i]);
        else --entries_;
    }
    free_bucket(b);
    floor_ = b;
    std::sort(run_.begin(), run_.end(), [](const Entry& x, const Entry& y) { return above(x, y); });
  }
  /// Keeps exactly one entry per present id: drops superseded entries and the duplicates that
  /// a remove followed by an insert with the same key leaves (both match the key array).
  void compact() {
    std::vector<Entry> cold, hot, run;
    cold.reserve(size_);
    auto keep = [this](const Entry& e, std::vector<Entry>& into) {
      if (!is_current(e)) return;
      into.push_back(e);
      key_[e.id] = kSeen;  // a later duplicate no longer matches
    };
    for (std::size_t i = run_pos_; i < run_.size(); ++i) keep(run_[i], run);  // stays sorted
    for (const Entry& e : hot_) keep(e, hot);
    for (std::size_t w = 0; w < kWords; ++w)
      while (nonempty_[w] != 0) {
        const auto b = static_cast<std::uint32_t>(w * 64 + 63 - std::size_t(std::countl_zero(nonempty_[w])));
        for (std::uint32_t c = head_[b], n = fill_[b]; c != kNone; c = chunk_next_[c], n = kChunk)
          for (std::uint32_t i = 0; i < n; ++i) keep(chunk(c)[i], cold);
        free_bucket(b);
      }
    for (const Entry& e : run) key_[e.id] = e.key;
    for (const Entry& e : hot) key_[e.id] = e.key;
    for (const Entry& e : cold) key_[e.id] = e.key;
    ADM_ASSERT(run.size() + hot.size() + cold.size() == size_);
    entries_ = run.size() + hot.size();
    run_.swap(run);
    run_pos_ = 0;
    hot_.swap(hot);
    std::make_heap(hot_.begin(), hot_.end(), Below{});
    for (const Entry& e : cold) push_entry(e);  // all below floor_: back to their buckets
  }

  std::uint32_t new_chunk() {
    if (!free_chunks_.empty()) {
      const std::uint32_t c = free_chunks_.back();
      free_chunks_.pop_back();
      return c;
    }
    const auto c = static_cast<std::uint32_t>(chunk_next_.size());
    chunk_next_.push_back(kNone);
    if (c % kChunksPerBlock == 0) blocks_.push_back(std::make_unique_for_overwrite<Entry[]>(kChunksPerBlock * kChunk));
    return c;
  }
  void free_bucket(std::uint32_t b) {
    for (std::uint32_t c = head_[b]; c != kNone;) {
      const std::uint32_t next = chunk_next_[c];
      free_chunks_.push_back(c);
      c = next;
    }
    head_[b] = kNone;
    fill_[b] = 0;
    const std::size_t w = b / 64;
    nonempty_[w] &= ~(std::uint64_t{1} << (b % 64));
    if (nonempty_[w] == 0) summary_ &= ~(std::uint64_t{1} << w);
  }
  Entry* chunk(std::uint32_t c) const noexcept {
    return blocks_[c / kChunksPerBlock].get() + std::size_t(c % kChunksPerBlock) * kChunk;
  }
  void mark(std::uint32_t b) noexcept {
    nonempty_[b / 64] |= std::uint64_t{1} << (b % 64);
    summary_ |= std::uint64_t{1} << (b / 64);
  }

  std::vector<float> key_;              // per id: current key, or kAbsent
  std::vector<Entry> run_;              // the bucket floor_, sorted; run_[run_pos_..] are left
  std::size_t run_pos_ = 0;
  bool top_in_run_ = false;             // top() returned run_[run_pos_] (else hot_.front())
  std::vector<Entry> hot_;              // binary max-heap of later inserts into buckets >= floor_
  std::uint32_t floor_ = kBuckets;      // lowest bucket that goes to the hot heap
  std::vector<std::unique_ptr<Entry[]>> blocks_;  // kChunksPerBlock chunks of kChunk entries each
  std::vector<std::uint32_t> chunk_next_, free_chunks_;
  std::vector<std::uint32_t> head_;     // per bucket: newest chunk (others are full)
  std::vector<std::uint32_t> fill_;     // per bucket: entries in the newest chunk
  std::array<std::uint64_t, kWords> nonempty_{};
  std::uint64_t summary_ = 0;           // bit w: nonempty_[w] != 0
  std::size_t size_ = 0, entries_ = 0;
};

}  // namespace adm
