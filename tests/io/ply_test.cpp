#include <gtest/gtest.h>

#include <cstring>

#include "adm/io/mesh_io.h"
#include "io/io_test_util.h"
#include "support/shapes.h"

namespace adm {
namespace {

using test::TempDir;
using test::write_text;

void expect_same(const Mesh& a, const Mesh& b) {
  ASSERT_EQ(a.n_vertices(), b.n_vertices());
  ASSERT_EQ(a.n_faces(), b.n_faces());
  for (Vertex v : a.vertices()) EXPECT_EQ(a.point(v), b.point(v));
  for (Face f : a.faces()) EXPECT_EQ(a.vertices(f), b.vertices(f));
  const auto ua = a.find_attribute<Vertex, Vec2>("v:uv"), ub = b.find_attribute<Vertex, Vec2>("v:uv");
  ASSERT_EQ(ua.has_value(), ub.has_value());
  if (ua) {
    for (Vertex v : a.vertices()) EXPECT_EQ((*ua)[v], (*ub)[v]);
  }
}

TEST(Ply, BinaryAndAsciiRoundTripExactly) {
  TempDir dir;
  Mesh m = test::grid(6, 4);
  for (Vertex v : m.vertices()) m.point(v) = m.point(v) / 7.0 + Vec3(0, 1e-12, std::acos(-1.0));
  for (auto enc : {io::PlyEncoding::kBinaryLittleEndian, io::PlyEncoding::kAscii}) {
    io::WriteOptions o;
    o.ply_encoding = enc;
    io::write_mesh(m, dir / "m.ply", o);
    io::ReadReport report;
    const Mesh r = io::read_mesh(dir / "m.ply", {}, &report);
    ADM_EXPECT_VALID(r);
    EXPECT_TRUE(report.has_uv);
    expect_same(m, r);
  }
}

TEST(Ply, ReadsOtherTypesAndSkipsUnknownProperties) {
  TempDir dir;
  write_text(dir / "t.ply",
             "ply\nformat ascii 1.0\ncomment hello\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property float z\nproperty uchar red\nproperty float s\nproperty float t\n"
             "element face 2\nproperty list uchar uint vertex_index\nproperty int flags\n"
             "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
             "0 0 0 255 0 0\n1 0 0 0 1 0\n1 1 0 0 1 1\n0 1 0 0 0 1\n3 0 1 2 7\n3 0 2 3 7\n0 1\n");
  io::ReadReport report;
  const Mesh m = io::read_mesh(dir / "t.ply", {}, &report);
  EXPECT_EQ(m.n_vertices(), 4u);
  EXPECT_EQ(m.n_faces(), 2u);
  EXPECT_TRUE(report.has_uv);
  EXPECT_EQ((*m.find_attribute<Vertex, Vec2>("v:uv"))[Vertex(2)], Vec2(1, 1));
}

std::string binary_triangle_ply(const char* format, bool big_endian) {
  std::string s = std::string("ply\nformat ") + format +
                  " 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const auto put = [&](const void* p, std::size_t n) {
    std::string bytes(static_cast<const char*>(p), n);
    if (big_endian) std::reverse(bytes.begin(), bytes.end());
    s += bytes;
  };
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  for (float f : xyz) put(&f, 4);
  s += '\3';
  for (std::int32_t i : {0, 1, 2}) put(&i, 4);
  return s;
}

TEST(Ply, ReadsBigEndianToo) {
  TempDir dir;
  write_text(dir / "be.ply", binary_triangle_ply("binary_big_endian", true));
  const Mesh m = io::read_mesh(dir / "be.ply");
  EXPECT_EQ(m.n_faces(), 1u);
  EXPECT_EQ(m.point(Vertex(1)), Vec3(1, 0, 0));
}

TEST(Ply, BadInputNamesTheFileAndLineOrRecord) {
  TempDir dir;
  const auto bad = [&](const std::string& text) {
    write_text(dir / "bad.ply", text);
    return io::read_mesh(dir / "bad.ply");
  };
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                           "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  ADM_EXPECT_INVALID(bad("PLY\n"), "bad.ply:1: not a PLY file");
  ADM_EXPECT_INVALID(bad("ply\nformat ascii 1.0\nelement vertex 3\n"), "no 'end_header'");
  ADM_EXPECT_INVALID(bad("ply\nformat ascii 1.0\nelement vertex -3\nend_header\n"), "bad.ply:3: element 'vertex' has an invalid count");
  ADM_EXPECT_INVALID(bad("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n"), "bad.ply:4: unknown property type 'quad'");
  ADM_EXPECT_INVALID(bad("ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nend_header\n0\n"), "needs scalar properties x, y and z");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1\n3 0 1 2\n"), "bad.ply:12: the record has too few values");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1 0 5\n3 0 1 2\n"), "bad.ply:12: the record has 1 values too many");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n"), "bad.ply:12: 'one' is not a number");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1 0\n4 0 1 2 0\n"), "bad.ply:13: a face with 4 vertices");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"), "bad.ply:13: triangle 0 (0, 1, 7) uses vertex 7");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"), "bad.ply:13: invalid vertex index");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n"), "bad.ply:12: vertex 2 has a non-finite");
  ADM_EXPECT_INVALID(bad(head + "0 0 0\n1 0 0\n0 1 0\n"), "bad.ply:12: unexpected end of file");
  std::string truncated = binary_triangle_ply("binary_little_endian", false);
  truncated.resize(truncated.size() - 3);
  ADM_EXPECT_INVALID(bad(truncated), "bad.ply: element 'face' record 0: unexpected end of file");
  ADM_EXPECT_INVALID(bad("ply\nformat binary_middle_endian 1.0\nend_header\n"), "unknown format");
}

TEST(Ply, AnAsciiListLengthBeyondAnyCountTypeIsRefused) {
  // Parsed as a double, 3e74 passed the integer check and reached a cast to size_t (UB,
  // found by fuzz_ply).
  test::TempDir dir;
  test::write_text(dir / "long.ply",
                   "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3e74 0 1 2\n");
  ADM_EXPECT_INVALID((void)io::read_mesh(dir / "long.ply"), "invalid list length");
}

}  // namespace
}  // namespace adm
