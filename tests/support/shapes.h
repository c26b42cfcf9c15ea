// Procedural test meshes and helpers shared by the test suites.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "adm/mesh/build.h"
#include "adm/mesh/mesh.h"

namespace adm::test {

struct Soup {
  std::vector<Vec3> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// nx x ny cells over [0,nx] x [0,ny], each cut by a diagonal alternating like a checkerboard.
Soup grid_soup(int nx, int ny);
/// The grid as a mesh with "v:uv" = (x / nx, y / ny).
Mesh grid(int nx, int ny);
/// An 8 x 8 grid without the cells (2,2) and (5,5): a disk with two holes, 3 boundary loops.
Mesh disk_with_holes();
/// An n x m torus (closed, genus 1, every vertex of valence 6).
Mesh torus(int n, int m);
/// The regular octahedron (closed, genus 0).
Mesh octahedron();

/// Every element slot of a mesh with its connectivity and the values of the integer
/// attributes "v:tag", "h:tag", "e:tag", "f:tag" (if present), for exact comparisons.
struct Snapshot {
  std::vector<std::string> lines;  // one per live element, sorted by kind and index
  bool operator==(const Snapshot&) const = default;
};
Snapshot snapshot(const Mesh& mesh);
/// The same, with each face's halfedges rotated to start at the smallest index: for
/// comparisons where the face's first halfedge is allowed to differ.
Snapshot canonical_snapshot(const Mesh& mesh);
/// The first differing line, for failure messages.
std::string first_difference(const Snapshot& a, const Snapshot& b);

/// Adds "v:tag", "h:tag", "e:tag", "f:tag" int attributes holding distinct values.
void add_tags(Mesh& mesh);

}  // namespace adm::test

#define ADM_EXPECT_VALID(mesh) EXPECT_NO_THROW((mesh).validate())
#define ADM_ASSERT_VALID(mesh) ASSERT_NO_THROW((mesh).validate())
