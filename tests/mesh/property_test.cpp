// Property tests: long random sequences of stellar operators on meshes with boundary,
// with holes and closed, with validate() after every operation.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "support/shapes.h"

namespace adm {
namespace {

constexpr int kOperations = 10000;

Mesh shape(int which) {
  switch (which) {
    case 0: return test::grid(6, 6);
    case 1: return test::disk_with_holes();
    default: return test::torus(8, 6);
  }
}

const char* shape_name(int which) {
  static const char* names[] = {"grid", "disk_with_holes", "torus"};
  return names[which];
}

// Deterministic across standard libraries (std::uniform_int_distribution is not).
struct Rng {
  std::mt19937 gen;
  explicit Rng(unsigned seed) : gen(seed) {}
  std::uint32_t below(std::size_t n) { return static_cast<std::uint32_t>(gen() % n); }
  bool chance(double p) { return static_cast<double>(gen()) < p * 4294967296.0; }
};

template <class H>
H random_live(const Mesh& m, Rng& rng, std::size_t size) {
  for (;;) {
    const H h(rng.below(size));
    if (!m.is_deleted(h)) return h;
  }
}

class RandomOperations : public ::testing::TestWithParam<int> {};

// Any legal operation, anywhere (welds of base vertices included): the mesh stays valid.
TEST_P(RandomOperations, EveryOperationKeepsTheMeshValid) {
  Mesh m = shape(GetParam());
  test::add_tags(m);
  const long long chi = m.euler_characteristic();
  const std::size_t loops = m.n_boundary_loops();
  Rng rng(1234u + static_cast<unsigned>(GetParam()));
  const std::size_t cap = 4 * m.n_faces();
  int splits = 0, welds = 0;
  for (int i = 0; i < kOperations; ++i) {
    const bool grow = m.n_faces() < cap / 4 || rng.chance(m.n_faces() < cap ? 0.55 : 0.2);
    bool done = false;
    if (!grow) {
      for (int attempt = 0; attempt < 20 && !done; ++attempt) {
        const Vertex v = random_live<Vertex>(m, rng, m.vertices_size());
        if (m.can_edge_weld(v)) { m.edge_weld(v); done = true; ++welds; }
        else if (m.can_face_weld(v)) { m.face_weld(v); done = true; ++welds; }
      }
    }
    if (!done) {
      if (rng.chance(0.8)) m.edge_split(random_live<Edge>(m, rng, m.edges_size()));
      else m.face_split(random_live<Face>(m, rng, m.faces_size()));
      ++splits;
    }
    ASSERT_NO_THROW(m.validate()) << shape_name(GetParam()) << " after operation " << i;
    // Stellar operators are local homeomorphisms: the topology never changes.
    ASSERT_EQ(m.euler_characteristic(), chi) << "operation " << i;
  }
  EXPECT_EQ(m.n_boundary_loops(), loops);
  EXPECT_GT(splits, kOperations / 4);
  EXPECT_GT(welds, kOperations / 4);
}

// Splits anywhere and welds that undo a split: welding everything back restores the base
// mesh exactly — every element's index, incidences, vertex halfedges and attributes.
TEST_P(RandomOperations, WeldingEverythingBackRestoresTheBaseExactly) {
  Mesh m = shape(GetParam());
  test::add_tags(m);
  const test::Snapshot base = test::canonical_snapshot(m);
  struct Made { Vertex v; bool face_split; std::vector<Vertex> ring; };
  std::vector<Made> made;
  const auto ring_of = [&](Vertex v) {
    std::vector<Vertex> r;
    for (Halfedge h : m.halfedges_in(v)) r.push_back(m.from_vertex(h));
    return r;
  };
  // A weld undoes v's split exactly when v's star is still the one its split made.
  const auto undoable = [&](const Made& x) {
    if (m.is_deleted(x.v) || ring_of(x.v) != x.ring) return false;
    return x.face_split ? m.can_face_weld(x.v) : m.can_edge_weld(x.v);
  };
  Rng rng(99u + static_cast<unsigned>(GetParam()));
  const std::size_t cap = 5 * m.n_faces();
  int undone = 0;
  for (int i = 0; i < kOperations; ++i) {
    bool done = false;
    if (!made.empty() && (m.n_faces() >= cap || rng.chance(0.45))) {
      for (int attempt = 0; attempt < 20 && !done; ++attempt) {
        const std::size_t k = rng.below(made.size());
        if (!undoable(made[k])) continue;
        if (made[k].face_split) m.face_weld(made[k].v);
        else m.edge_weld(made[k].v);
        made.erase(made.begin() + static_cast<std::ptrdiff_t>(k));
        done = true;
        ++undone;
      }
    }
    if (!done) {
      Made x;
      x.face_split = rng.chance(0.15);
      x.v = x.face_split ? m.face_split(random_live<Face>(m, rng, m.faces_size()))
                         : m.edge_split(random_live<Edge>(m, rng, m.edges_size()));
      x.ring = ring_of(x.v);
      made.push_back(std::move(x));
    }
    ASSERT_NO_THROW(m.validate()) << shape_name(GetParam()) << " after operation " << i;
  }
  EXPECT_GT(undone, kOperations / 5);
  // Unwind: the most recent surviving split is always undoable.
  while (!made.empty()) {
    ASSERT_TRUE(undoable(made.back())) << made.back().v;
    if (made.back().face_split) m.face_weld(made.back().v);
    else m.edge_weld(made.back().v);
    made.pop_back();
  }
  ADM_ASSERT_VALID(m);
  const test::Snapshot restored = test::canonical_snapshot(m);
  ASSERT_EQ(base, restored) << test::first_difference(base, restored);
  m.garbage_collection();
  ADM_ASSERT_VALID(m);
  EXPECT_EQ(base, test::canonical_snapshot(m));
}

INSTANTIATE_TEST_SUITE_P(Shapes, RandomOperations, ::testing::Values(0, 1, 2),
                         [](const ::testing::TestParamInfo<int>& p) { return std::string(shape_name(p.param)); });

}  // namespace
}  // namespace adm
