#include <gtest/gtest.h>

#include "adm/io/mesh_io.h"
#include "io/io_test_util.h"
#include "support/shapes.h"

namespace adm {
namespace {

using test::TempDir;
using test::write_text;

TEST(Obj, ReadsTheBundledFaceWithItsUVs) {
  io::ReadReport report;
  const Mesh m = io::read_mesh(std::string(ADM_DATA_DIR) + "/face/canonical_face_468.obj", {}, &report);
  ADM_EXPECT_VALID(m);
  // Facts stated by the data's NOTICE: 468 vertices, 898 triangles, one boundary loop of 36.
  EXPECT_EQ(m.n_vertices(), 468u);
  EXPECT_EQ(m.n_faces(), 898u);
  ASSERT_EQ(m.n_boundary_loops(), 1u);
  EXPECT_EQ(m.boundary_loops()[0].size(), 36u);
  EXPECT_EQ(m.euler_characteristic(), 1);
  EXPECT_TRUE(report.has_uv);
  EXPECT_EQ(report.seam_splits, 0u);
  const auto uv = m.find_attribute<Vertex, Vec2>("v:uv");
  ASSERT_TRUE(uv.has_value());
  double umin = 1, umax = 0;
  for (Vertex v : m.vertices()) { umin = std::min(umin, (*uv)[v].x()); umax = std::max(umax, (*uv)[v].x()); }
  EXPECT_NEAR(umin, 0.0076, 1e-4);
  EXPECT_NEAR(umax, 0.9924, 1e-4);
}

TEST(Obj, WriteThenReadRoundTripsExactly) {
  TempDir dir;
  Mesh m = test::grid(5, 3);
  // Coordinates that need all 17 digits.
  for (Vertex v : m.vertices()) m.point(v) = m.point(v) / 3.0 + Vec3(1e-9, -std::sqrt(2.0), 0.1);
  io::write_mesh(m, dir / "grid.obj");
  const Mesh r = io::read_mesh(dir / "grid.obj");
  ASSERT_EQ(r.n_vertices(), m.n_vertices());
  ASSERT_EQ(r.n_faces(), m.n_faces());
  const auto uv0 = *m.find_attribute<Vertex, Vec2>("v:uv");
  const auto uv1 = *r.find_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) {
    EXPECT_EQ(r.point(v), m.point(v));
    EXPECT_EQ(uv1[v], uv0[v]);
  }
  for (Face f : m.faces()) EXPECT_EQ(r.vertices(f), m.vertices(f));
}

TEST(Obj, WritingSkipsDeletedElements) {
  TempDir dir;
  Mesh m = test::grid(3, 3);
  const Vertex w = m.edge_split(*m.edges().begin());
  m.edge_weld(w);
  ASSERT_TRUE(m.has_garbage());
  io::write_mesh(m, dir / "g.obj");
  const Mesh r = io::read_mesh(dir / "g.obj");
  EXPECT_EQ(r.n_vertices(), m.n_vertices());
  EXPECT_EQ(r.n_faces(), m.n_faces());
  ADM_EXPECT_VALID(r);
}

TEST(Obj, APositionWithTwoTextureCoordinatesBecomesTwoVertices) {
  TempDir dir;
  // A square cut along its diagonal 1-3 with a UV seam there: 4 positions, 6 (v, vt) pairs.
  write_text(dir / "seam.obj",
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
             "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0\nvt 0.5 1\n"
             "f 1/1 2/5 4/4\nf 2/2 3/3 4/6\n");
  io::ReadReport report;
  const Mesh m = io::read_mesh(dir / "seam.obj", {}, &report);
  ADM_EXPECT_VALID(m);
  EXPECT_EQ(m.n_vertices(), 6u);
  EXPECT_EQ(report.seam_splits, 2u);
  EXPECT_EQ(m.n_boundary_loops(), 2u);  // the seam cuts the square in two
}

TEST(Obj, PositionsWithoutTextureCoordinates) {
  TempDir dir;
  write_text(dir / "t.obj", "# a triangle\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 1\nf 1//1 2//1 3//1\n");
  io::ReadReport report;
  const Mesh m = io::read_mesh(dir / "t.obj", {}, &report);
  EXPECT_EQ(m.n_vertices(), 3u);
  EXPECT_EQ(report.isolated_vertices, 1u);
  EXPECT_FALSE(report.has_uv);
  EXPECT_FALSE(m.has_attribute<Vertex>("v:uv"));
  io::ReadOptions keep;
  keep.keep_isolated_vertices = true;
  EXPECT_EQ(io::read_mesh(dir / "t.obj", keep).n_vertices(), 4u);
  // Negative indices count back from the last vertex.
  write_text(dir / "neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n");
  EXPECT_EQ(io::read_mesh(dir / "neg.obj").n_faces(), 1u);
}

TEST(Obj, BadInputNamesTheFileAndLine) {
  TempDir dir;
  const auto bad = [&](const std::string& text) {
    write_text(dir / "bad.obj", text);
    return io::read_mesh(dir / "bad.obj");
  };
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  ADM_EXPECT_INVALID(bad("v 0 0 0\nv 1 x 0\n"), "bad.obj:2: 'x' is not a number");
  ADM_EXPECT_INVALID(bad("v 0 0 0\nv 1 0\n"), "bad.obj:2: 'v' needs 3 coordinates");
  ADM_EXPECT_INVALID(bad("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), "bad.obj:2: non-finite");
  ADM_EXPECT_INVALID(bad(tri + "v 1 1 0\nf 1 2 3 4\n"), "bad.obj:5: face with 4 vertices");
  ADM_EXPECT_INVALID(bad(tri + "f 1 2 4\n"), "bad.obj:4: face refers to vertex 4, but the file has 3");
  ADM_EXPECT_INVALID(bad(tri + "f 0 1 2\n"), "bad.obj:4: malformed face vertex '0'");
  ADM_EXPECT_INVALID(bad(tri + "f 1 2 2\n"), "bad.obj:4: triangle 0 (0, 1, 1) is degenerate");
  ADM_EXPECT_INVALID(bad(tri + "v 1 1 0\nf 1 2 3\n\n# c\nf 1 2 4\n"), "bad.obj:8: triangles 0");
  ADM_EXPECT_INVALID(bad(tri + "vt 0 0\nf 1/1 2/1 3/1\nf 1 3 2\n"), "bad.obj:6: this face has no texture");
  ADM_EXPECT_INVALID(bad(tri + "v 1 1 0\nv 2 2 0\nf 1 2 3\nf 3 4 5\n"), "bad.obj:3: vertex 2 is non-manifold");
  EXPECT_THROW((void)io::read_mesh(dir / "missing.obj"), IOError);
  ADM_EXPECT_INVALID((void)io::read_mesh(dir / "mesh.stl"), "unsupported mesh format '.stl'");
}

TEST(Obj, NegativeIndicesCountBackFromTheirFaceNotFromTheEnd) {
  // OBJ's relative indices: -1 is the last v before the face (found by fuzz_obj: an index
  // valid for the whole file but not at its face reached past the vertex array).
  test::TempDir dir;
  test::write_text(dir / "ok.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 9 9 9\nv 8 8 8\n");
  const Mesh m = io::read_mesh(dir / "ok.obj");
  EXPECT_EQ(m.n_faces(), 1u);
  EXPECT_EQ(m.n_vertices(), 3u);  // the two after the face are isolated, dropped
  test::write_text(dir / "early.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
  ADM_EXPECT_INVALID((void)io::read_mesh(dir / "early.obj"), "early.obj:3");
}

TEST(Obj, ASkinWeightLineWithAHugeJointIdIsRefusedNamingItsLine) {
  // tinyobjloader's "vw" extension converts joint ids to int unchecked: 1e308 was undefined
  // behaviour (found by fuzz_obj). adm ignores skin weights; their numbers must be small.
  test::TempDir dir;
  const std::string triangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  test::write_text(dir / "ok.obj", triangle + "vw 0 1 0.5 2 0.5\n");
  EXPECT_EQ(io::read_mesh(dir / "ok.obj").n_faces(), 1u);
  // "0e3108" is 0 * inf = NaN to tinyobjloader's own parser (found by fuzz_obj); a long mantissa is inf.
  for (const char* line : {"vw 0 01e308\n", "vw 0 1e308abc 0.5\n", "vw 0 nan 1\n", "vw 0 0 0.5 # 1e400\n", "vw 0 0e3108\n",
                           "vw 0 -0E400 1\n", "vw 0 0.0000000000000000000000000000000000000001 1\n"}) {
    test::write_text(dir / "huge.obj", triangle + line);
    ADM_EXPECT_INVALID((void)io::read_mesh(dir / "huge.obj"), "huge.obj:5: 'vw'");
  }
  // A lone CR ends a line for tinyobjloader: "#\rvw ..." is a comment, then a 'vw' line
  // (found by fuzz_obj). Lines are counted the same way, CR LF as one.
  test::write_text(dir / "cr.obj", "v 0 0 0\r\nv 1 0 0\rv 0 1 0\nf 1 2 3\r#\rvw 0 01e60 1\n");
  ADM_EXPECT_INVALID((void)io::read_mesh(dir / "cr.obj"), "cr.obj:6: 'vw'");
  test::write_text(dir / "cr-ok.obj", "v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r");
  EXPECT_EQ(io::read_mesh(dir / "cr-ok.obj").n_faces(), 1u);
  test::write_text(dir / "cr-bad.obj", "v 0 0 0\r\nv 1 0 0\rv 0 1\n");
  ADM_EXPECT_INVALID((void)io::read_mesh(dir / "cr-bad.obj"), "cr-bad.obj:3:");
}

}  // namespace
}  // namespace adm
