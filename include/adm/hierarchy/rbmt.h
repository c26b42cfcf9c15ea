// Converting any manifold, oriented triangle mesh into RBMT form — a union of basic blocks,
// the base of a 4-8 hierarchy [GVV §4.2, §5.1] (adaptive-mesh.md §5).
//
// Both methods choose a set of edges to split such that no face touches two of them — a
// matching in the dual graph extended with one virtual node per boundary edge — split them
// (an interior edge: its 2 faces become 4; a boundary edge: 1 becomes 2), then split every
// face no split touched 1 -> 3 at its centroid. Every resulting face then has an old edge as
// its subdivision edge and the mesh is a union of blocks, with or without boundary and holes.
// With k interior, b boundary and u face splits (2k + b + u = F):
//     F' = 4k + 2b + 3u,    V' = V + k + b + u,    so F'/F = 2 + u/F >= 2.
//
//  * kGreedy: the edges by decreasing length, each taken unless a face beside it is already
//    taken (A48's make_triquad, which explains the paper's 113 V / 195 T -> 233 V / 414 T).
//  * kMatching: Edmonds' maximum-cardinality matching (Boost.Graph) on the dual graph with
//    one virtual node per boundary face, the virtual nodes joined to each other so that
//    unused ones pair up among themselves: a maximum matching of that graph leaves at most
//    one face more for a 1 -> 3 split than the fewest possible, so F' is within 3 of the
//    minimum (in practice u = 0 and F' = 2F on most meshes). Near-linear in practice, so it
//    converts 100,000-face meshes in well under a second. Boost 1.74's weighted blossom
//    (maximum_weighted_matching), the textbook exact method, does not terminate on some of
//    these graphs and is cubic anyway, so it is not used. Above `clique_limit` boundary faces
//    the virtual nodes are joined in a cycle instead, which loses the bound (still never
//    worse than greedy: the greedy result is taken if it is better).
// Edge lengths are measured in (u,v) when the mesh has "v:uv", else in 3D.
#pragma once

#include <cstddef>
#include <string>

#include "adm/hierarchy/hierarchy.h"
#include "adm/mesh/mesh.h"

namespace adm {

enum class RbmtMethod { kGreedy, kMatching };

struct RbmtOptions {
  RbmtMethod method = RbmtMethod::kMatching;
  /// Most boundary faces for which the virtual nodes form a clique (the within-one bound).
  std::size_t clique_limit = 3000;
};

struct RbmtReport {
  std::size_t vertices_in = 0, faces_in = 0;
  std::size_t vertices_out = 0, faces_out = 0;
  std::size_t interior_splits = 0, boundary_splits = 0, face_splits = 0;
  /// The input was already a union of blocks and was kept as it is.
  bool already_rbmt = false;
  /// Which algorithm chose the splits ("greedy", "max-weight matching", ...).
  std::string algorithm;
  /// True when the face count is provably minimal: no face was left for a 1 -> 3 split
  /// (u = 0, so F' = 2F).
  bool optimal = false;
};

/// Converts `mesh` to RBMT form (faces start with their subdivision edge; see Hierarchy).
/// New vertices get (u,v) at the edge midpoint / face centroid and their position from
/// `sampler` if given, else by interpolating the positions. A mesh already in RBMT form is
/// returned unchanged (report.already_rbmt). Checks the (u,v) orientation first.
/// \throws InvalidInput for a degenerate or flipped (u,v) triangle, before any change.
[[nodiscard]] Mesh to_rbmt(Mesh mesh, const RbmtOptions& options = {}, RbmtReport* report = nullptr,
                           Sampler* sampler = nullptr);

}  // namespace adm
