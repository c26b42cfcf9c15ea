// An indexed binary max-heap of element ids (32-bit) with float keys: insert-or-update,
// remove and contains in O(log n) / O(1), ties broken by the smaller id so that the order
// of extraction is reproducible. Used for the refinement and simplification fronts.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

namespace adm {

class IndexedMaxHeap {
 public:
  static constexpr std::uint32_t kAbsent = 0xFFFFFFFFu;

  struct Entry {
    float key;
    std::uint32_t id;
  };

  [[nodiscard]] bool empty() const noexcept { return heap_.empty(); }
  [[nodiscard]] std::size_t size() const noexcept { return heap_.size(); }
  [[nodiscard]] bool contains(std::uint32_t id) const noexcept { return id < pos_.size() && pos_[id] != kAbsent; }
  [[nodiscard]] const Entry& top() const { return heap_.front(); }
  [[nodiscard]] float key(std::uint32_t id) const { return heap_[pos_[id]].key; }

  void reserve(std::size_t ids, std::size_t entries) {
    pos_.reserve(ids);
    heap_.reserve(entries);
  }
  void clear() {
    for (const Entry& e : heap_) pos_[e.id] = kAbsent;
    heap_.clear();
  }
  /// Inserts id with key, or changes its key if present.
  void insert(std::uint32_t id, float key) {
    if (id >= pos_.size()) pos_.resize(static_cast<std::size_t>(id) + 1, kAbsent);
    std::uint32_t i = pos_[id];
    if (i == kAbsent) {
      i = static_cast<std::uint32_t>(heap_.size());
      heap_.push_back({key, id});
      pos_[id] = i;
      up(i);
    } else {
      const float old = heap_[i].key;
      heap_[i].key = key;
      if (key > old) up(i);
      else down(i);
    }
  }
  /// Removes id if present.
  void remove(std::uint32_t id) {
    if (!contains(id)) return;
    const std::uint32_t i = pos_[id];
    const std::uint32_t last = static_cast<std::uint32_t>(heap_.size() - 1);
    pos_[id] = kAbsent;
    if (i != last) {
      const std::uint32_t moved = heap_[last].id;
      place(i, heap_[last]);
      heap_.pop_back();
      up(i);
      down(pos_[moved]);  // a no-op if it moved up
    } else {
      heap_.pop_back();
    }
  }
  Entry pop() {
    const Entry e = heap_.front();
    remove(e.id);
    return e;
  }
  [[nodiscard]] std::size_t bytes() const noexcept {
    return pos_.capacity() * sizeof(std::uint32_t) + heap_.capacity() * sizeof(Entry);
  }
  /// The entries in heap order (for iteration, e.g. to re-key everything).
  [[nodiscard]] const std::vector<Entry>& entries() const noexcept { return heap_; }

 private:
  static bool above(const Entry& a, const Entry& b) noexcept {
    return a.key > b.key || (a.key == b.key && a.id < b.id);
  }
  void place(std::uint32_t i, const Entry& e) {
    heap_[i] = e;
    pos_[e.id] = i;
  }
  void up(std::uint32_t i) {
    const Entry e = heap_[i];
    while (i > 0) {
      const std::uint32_t parent = (i - 1) / 2;
      if (!above(e, heap_[parent])) break;
      place(i, heap_[parent]);
      i = parent;
    }
    place(i, e);
  }
  void down(std::uint32_t i) {
    const Entry e = heap_[i];
    const auto n = static_cast<std::uint32_t>(heap_.size());
    for (;;) {
      std::uint32_t child = 2 * i + 1;
      if (child >= n) break;
      if (child + 1 < n && above(heap_[child + 1], heap_[child])) ++child;
      if (!above(heap_[child], e)) break;
      place(i, heap_[child]);
      i = child;
    }
    place(i, e);
  }

  std::vector<Entry> heap_;
  std::vector<std::uint32_t> pos_;
};

}  // namespace adm
