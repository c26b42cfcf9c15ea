// The fronts' priority queues against a reference ordered set: both must extract in the
// same order (largest key first, ties by the smaller id) through any mix of inserts,
// re-keyings, removals and pops, including equal keys, signed zeros and infinities.
#include <gtest/gtest.h>

#include <limits>
#include <map>
#include <random>
#include <set>

#include "adm/hierarchy/bucket_queue.h"
#include "adm/hierarchy/indexed_heap.h"

namespace {

struct Reference {
  struct Order {
    bool operator()(const std::pair<float, std::uint32_t>& a, const std::pair<float, std::uint32_t>& b) const {
      return a.first > b.first || (a.first == b.first && a.second < b.second);
    }
  };
  std::set<std::pair<float, std::uint32_t>, Order> order;
  std::map<std::uint32_t, float> key;
  void insert(std::uint32_t id, float k) {
    remove(id);
    order.insert({k, id});
    key[id] = k;
  }
  void remove(std::uint32_t id) {
    if (auto it = key.find(id); it != key.end()) {
      order.erase({it->second, id});
      key.erase(it);
    }
  }
};

template <class Queue>
class QueueTest : public ::testing::Test {};
using Queues = ::testing::Types<adm::IndexedMaxHeap, adm::BucketMaxQueue>;
TYPED_TEST_SUITE(QueueTest, Queues);

float draw_key(std::mt19937& rng) {
  constexpr float inf = std::numeric_limits<float>::infinity();
  static const float special[] = {0.0f, -0.0f, inf, -inf, 1.0f, 1.0f, -1.0f, 1e-30f, 3e38f};
  switch (rng() % 4) {
    case 0: return special[rng() % std::size(special)];
    case 1: return float(rng() % 8) * 0.25f;  // many exact ties
    default: {
      std::uniform_real_distribution<float> exponent(-20, 20);
      const float sign = rng() % 5 == 0 ? -1.0f : 1.0f;
      return sign * std::exp2(exponent(rng));
    }
  }
}

TYPED_TEST(QueueTest, ExtractsInTheOrderOfAnOrderedSet) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    std::mt19937 rng(seed);
    TypeParam q;
    Reference ref;
    const std::uint32_t ids = seed % 2 == 0 ? 64 : 5000;  // dense re-use or a wide id range
    for (int step = 0; step < 60000; ++step) {
      const auto op = static_cast<unsigned>(rng() % 10);
      const auto id = static_cast<std::uint32_t>(rng() % ids);
      if (op < 5) {
        const float k = draw_key(rng);
        q.insert(id, k);
        ref.insert(id, k + 0.0f);
      } else if (op < 7) {
        q.remove(id);
        ref.remove(id);
      } else if (!ref.order.empty()) {
        const auto [k, i] = *ref.order.begin();
        const auto top = q.top();
        ASSERT_EQ(top.id, i) << "seed " << seed << " step " << step;
        ASSERT_EQ(top.key, k);
        if (op < 9) {
          const auto popped = q.pop();
          ASSERT_EQ(popped.id, i);
          ref.remove(i);
        }
      }
      ASSERT_EQ(q.size(), ref.key.size());
      ASSERT_EQ(q.empty(), ref.key.empty());
      ASSERT_EQ(q.contains(id), ref.key.count(id) == 1);
      if (ref.key.count(id) == 1) {
        ASSERT_EQ(q.key(id), ref.key[id]);
      }
    }
    while (!ref.order.empty()) {  // drain
      const auto [k, i] = *ref.order.begin();
      const auto popped = q.pop();
      ASSERT_EQ(popped.id, i);
      ASSERT_EQ(popped.key, k);
      ref.remove(i);
    }
    EXPECT_TRUE(q.empty());
  }
}

TYPED_TEST(QueueTest, ClearEmptiesAndTheQueueStaysUsable) {
  TypeParam q;
  for (std::uint32_t i = 0; i < 1000; ++i) q.insert(i, float(i % 37));
  q.clear();
  EXPECT_TRUE(q.empty());
  EXPECT_FALSE(q.contains(5));
  q.insert(7, 2.0f);
  q.insert(3, 2.0f);
  q.insert(9, 5.0f);
  EXPECT_EQ(q.pop().id, 9u);
  EXPECT_EQ(q.pop().id, 3u);
  EXPECT_EQ(q.pop().id, 7u);
  EXPECT_TRUE(q.empty());
}

TEST(BucketMaxQueue, MemoryStaysProportionalToTheLiveIdsUnderChurn) {
  // Re-keying leaves stale entries behind; compaction must bound them.
  adm::BucketMaxQueue q;
  std::mt19937 rng(7);
  for (int step = 0; step < 2'000'000; ++step) q.insert(static_cast<std::uint32_t>(rng() % 100), float(rng() % 1000));
  EXPECT_EQ(q.size(), 100u);
  EXPECT_LE(q.entries(), 100u + 100u / 4 + 4096u);
  // Removing and re-inserting with the same key leaves an old entry that matches again.
  for (int step = 0; step < 2'000'000; ++step) {
    const auto id = static_cast<std::uint32_t>(rng() % 100);
    const float k = q.contains(id) ? q.key(id) : 1.0f;
    q.remove(id);
    q.insert(id, k);
  }
  EXPECT_EQ(q.size(), 100u);
  EXPECT_LE(q.entries(), 100u + 100u / 4 + 4096u);
  EXPECT_LT(q.bytes(), std::size_t{1} << 20);
  std::uint32_t popped = 0;
  while (!q.empty()) {
    q.pop();
    ++popped;
  }
  EXPECT_EQ(popped, 100u);  // one entry per id, duplicates gone
}

}  // namespace

TEST(BucketMaxQueue, UpcomingShowsTheNextPopsWhenNothingIsInsertedInBetween) {
  // upcoming() is a prefetch hint: it must be a prefix of what pop() returns after top(),
  // as long as no key is inserted in between (stale entries aside, which it may show).
  std::mt19937 rng(11);
  adm::BucketMaxQueue q;
  for (std::uint32_t id = 0; id < 5000; ++id) q.insert(id, float(rng() % 64) * 0.125f);
  for (std::uint32_t id = 0; id < 5000; id += 7) q.remove(id);
  std::size_t checked = 0;
  while (!q.empty()) {
    (void)q.top();
    const auto next = q.upcoming();
    std::vector<adm::BucketMaxQueue::Entry> shown;
    for (const auto& e : next)
      if (q.contains(e.id) && q.key(e.id) == e.key) shown.push_back(e);  // drop stale ones
    if (shown.size() > 4) shown.resize(4);
    q.pop();
    for (const auto& e : shown) {
      ASSERT_FALSE(q.empty());
      const auto p = q.pop();
      ASSERT_EQ(p.id, e.id);
      ASSERT_EQ(p.key, e.key);
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000u);  // the run really does look ahead
}
