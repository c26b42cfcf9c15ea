// adm::BucketMaxQueue — the priority queue of the adaptation fronts: a drop-in replacement
// for IndexedMaxHeap with the same extraction order (largest key first, ties broken by the
// smaller id), built for the access pattern of adaptive refinement, where almost every new
// key is far below the current maximum (a child edge's error is a fraction of its parent's).
//
// Structure (a bucket queue as in ROAM [ROAMq], made exact):
//  * keys are cut into kBuckets buckets by their leading bits, order-preserving (sign,
//    exponent and 3 mantissa bits: 8 buckets per octave), so bucket order is key order;
//  * the entries of the highest buckets sit in a small binary heap ("hot"), exactly ordered;
//    an entry of a lower bucket is appended to that bucket's chunk list, unordered, in O(1);
//  * when the hot heap runs dry, the highest non-empty bucket is moved into it and heapified
//    in O(its size);
//  * each id's current key is kept in a per-id array, which gives membership and makes
//    removal and re-keying lazy: the superseded entry stays where it is and is dropped when
//    it reaches the top of the hot heap (or at a compaction, which runs when stale entries
//    outnumber live ones, so memory stays O(live ids)).
// top() therefore always shows a present id with its current key.
//
// Cost: insert O(1) below the hot heap, O(log hot) into it; remove O(1); top/pop amortised
// O(log hot) plus the O(1) share of moving a bucket. Memory: 4 bytes per id (the key array)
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
      if (hot_.empty()) {
        refill();
        continue;  // the bucket may have held only stale entries
      }
      if (is_current(hot_.front())) return hot_.front();
      pop_hot();
    }
  }
  Entry pop() {
    const Entry e = top();
    remove(e.id);
    pop_hot();
    return e;
  }

  /// Heap bytes held.
  [[nodiscard]] std::size_t bytes() const noexcept {
    return key_.capacity() * sizeof(float) + hot_.capacity() * sizeof(Entry) +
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
  /// Moves the highest non-empty bucket into the (empty) hot heap, dropping stale entries.
  void refill() {
    ADM_ASSERT(hot_.empty() && summary_ != 0);
    const auto w = std::size_t(63 - std::countl_zero(summary_));
    const auto b = static_cast<std::uint32_t>(w * 64 + 63 - std::size_t(std::countl_zero(nonempty_[w])));
    for (std::uint32_t c = head_[b], n = fill_[b]; c != kNone; c = chunk_next_[c], n = kChunk) {
      const Entry* entries = chunk(c);
      for (std::uint32_t i = 0; i < n; ++i)
        if (is_current(entries[i])) hot_.push_back(entries[i]);
        else --entries_;
    }
    free_bucket(b);
    floor_ = b;
    std::make_heap(hot_.begin(), hot_.end(), Below{});
  }
  /// Keeps exactly one entry per present id: drops superseded entries and the duplicates that
  /// a remove followed by an insert with the same key leaves (both match the key array).
  void compact() {
    std::vector<Entry> cold, hot;
    cold.reserve(size_);
    auto keep = [this](const Entry& e, std::vector<Entry>& into) {
      if (!is_current(e)) return;
      into.push_back(e);
      key_[e.id] = kSeen;  // a later duplicate no longer matches
    };
    for (const Entry& e : hot_) keep(e, hot);
    for (std::size_t w = 0; w < kWords; ++w)
      while (nonempty_[w] != 0) {
        const auto b = static_cast<std::uint32_t>(w * 64 + 63 - std::size_t(std::countl_zero(nonempty_[w])));
        for (std::uint32_t c = head_[b], n = fill_[b]; c != kNone; c = chunk_next_[c], n = kChunk)
          for (std::uint32_t i = 0; i < n; ++i) keep(chunk(c)[i], cold);
        free_bucket(b);
      }
    for (const Entry& e : hot) key_[e.id] = e.key;
    for (const Entry& e : cold) key_[e.id] = e.key;
    ADM_ASSERT(hot.size() + cold.size() == size_);
    entries_ = hot.size();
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
  std::vector<Entry> hot_;              // binary max-heap of the buckets >= floor_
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
