// Mesh::validate(): every invariant of the half-edge structure, each failure naming the
// invariant and the element.
#include <algorithm>
#include <sstream>

#include "adm/mesh/mesh.h"

namespace adm {

namespace {
template <class... Args>
[[noreturn]] void broken(const Args&... args) {
  detail::throw_topology_error(detail::concat("Mesh::validate: ", args...));
}
}  // namespace

void Mesh::validate() const {
  const std::size_t nv = vh_.size(), nh = he_.size(), nf = fh_.size();
  if (nh % 2 != 0) broken("odd number of halfedges (", nh, ")");

  // Attribute arrays have one value per element slot.
  const auto check_attrs = [](const detail::AttributeSet& set, std::size_t n, const char* kind) {
    for (const auto& a : set.arrays())
      if (a->size() != n) broken(kind, " attribute '", a->name(), "' has ", a->size(), " values for ", n, " slots");
  };
  check_attrs(vattrs_, nv, "vertex");
  check_attrs(hattrs_, nh, "halfedge");
  check_attrs(eattrs_, nh / 2, "edge");
  check_attrs(fattrs_, nf, "face");
  if (!points_.is_valid()) broken("the 'v:point' attribute is missing");

  // Live counts and free lists.
  std::size_t live_v = 0, live_e = 0, live_f = 0;
  for (std::size_t v = 0; v < nv; ++v) live_v += vh_[v] != kDeleted;
  for (std::size_t e = 0; e < nh / 2; ++e) {
    const bool del0 = he_[2 * e].to == kDeleted, del1 = he_[2 * e + 1].to == kDeleted;
    if (del0 != del1) broken("edge e", e, " is half deleted");
    live_e += !del0;
  }
  for (std::size_t f = 0; f < nf; ++f) live_f += fh_[f][0] != kDeleted;
  if (live_v != n_vertices_) broken("vertex count ", n_vertices_, " but ", live_v, " live vertices");
  if (live_e != n_edges_) broken("edge count ", n_edges_, " but ", live_e, " live edges");
  if (live_f != n_faces_) broken("face count ", n_faces_, " but ", live_f, " live faces");
  const auto check_free = [](const std::vector<std::uint32_t>& list, std::size_t size, std::size_t dead,
                             auto is_deleted_at, const char* kind) {
    if (list.size() != dead) broken(kind, " free list has ", list.size(), " entries for ", dead, " deleted");
    std::vector<std::uint32_t> sorted(list);
    std::sort(sorted.begin(), sorted.end());
    for (std::size_t i = 0; i < sorted.size(); ++i) {
      if (sorted[i] >= size || !is_deleted_at(sorted[i])) broken(kind, " free list holds live slot ", sorted[i]);
      if (i > 0 && sorted[i] == sorted[i - 1]) broken(kind, " free list holds slot ", sorted[i], " twice");
    }
  };
  check_free(free_vertices_, nv, nv - live_v, [&](std::uint32_t i) { return vh_[i] == kDeleted; }, "vertex");
  check_free(free_edges_, nh / 2, nh / 2 - live_e, [&](std::uint32_t i) { return he_[2 * i].to == kDeleted; }, "edge");
  check_free(free_faces_, nf, nf - live_f, [&](std::uint32_t i) { return fh_[i][0] == kDeleted; }, "face");

  // Halfedges: targets, twins, links.
  std::vector<std::uint32_t> out_degree(nv, 0), boundary_out(nv, 0), boundary_in_links(nh, 0);
  for (std::uint32_t h = 0; h < nh; ++h) {
    const HalfedgeRecord& r = he_[h];
    if (r.to == kDeleted) continue;
    if (r.to >= nv || vh_[r.to] == kDeleted) broken("halfedge h", h, " points to a missing vertex ", r.to);
    const std::uint32_t from = he_[h ^ 1u].to;
    if (from == r.to) broken("edge e", h / 2, " is a loop at vertex v", r.to);
    ++out_degree[from];
    if (r.link & kBoundaryBit) {
      const std::uint32_t n = r.link & kIndexMask;
      if (n >= nh || he_[n].to == kDeleted) broken("boundary halfedge h", h, " has a missing next h", n);
      if (!(he_[n].link & kBoundaryBit)) broken("boundary halfedge h", h, ": next h", n, " is not a boundary halfedge");
      if (he_[n ^ 1u].to != r.to) broken("boundary halfedge h", h, ": next h", n, " does not start at its target");
      if ((he_[h ^ 1u].link & kBoundaryBit)) broken("edge e", h / 2, " has no face on either side");
      ++boundary_out[from];
      ++boundary_in_links[n];
    } else {
      const std::uint32_t f = r.link >> 2, slot = r.link & 3u;
      if (f >= nf || fh_[f][0] == kDeleted) broken("halfedge h", h, " lies in a missing face f", f);
      if (slot > 2 || fh_[f][slot] != h) broken("halfedge h", h, " says it is slot ", slot, " of f", f, " but is not");
    }
  }
  for (std::uint32_t h = 0; h < nh; ++h)
    if (he_[h].to != kDeleted && (he_[h].link & kBoundaryBit) && boundary_in_links[h] != 1)
      broken("boundary halfedge h", h, " follows ", boundary_in_links[h], " boundary halfedges instead of one");

  // Faces: closed cycles of three distinct vertices.
  for (std::uint32_t f = 0; f < nf; ++f) {
    const auto& t = fh_[f];
    if (t[0] == kDeleted) continue;
    for (std::size_t k = 0; k < 3; ++k) {
      if (t[k] >= nh || he_[t[k]].to == kDeleted) broken("face f", f, " has a missing halfedge h", t[k]);
      if (he_[t[k]].link != ((f << 2) | static_cast<std::uint32_t>(k))) broken("face f", f, ": halfedge h", t[k], " does not point back to it");
      if (he_[t[(k + 1) % 3] ^ 1u].to != he_[t[k]].to) broken("face f", f, ": halfedges do not form a cycle");
    }
    if (he_[t[0]].to == he_[t[1]].to || he_[t[1]].to == he_[t[2]].to || he_[t[0]].to == he_[t[2]].to)
      broken("face f", f, " has a repeated vertex");
  }

  // Vertices: outgoing halfedge, boundary convention, one fan.
  for (std::uint32_t v = 0; v < nv; ++v) {
    const std::uint32_t h0 = vh_[v];
    if (h0 == kDeleted) continue;
    if (h0 == kInvalid) {
      if (out_degree[v] != 0) broken("vertex v", v, " has edges but no halfedge");
      continue;
    }
    if (h0 >= nh || he_[h0].to == kDeleted || he_[h0 ^ 1u].to != v) broken("vertex v", v, ": halfedge h", h0, " does not leave it");
    if (boundary_out[v] > 1) broken("vertex v", v, " is non-manifold: the boundary passes through it ", boundary_out[v], " times");
    if (boundary_out[v] == 1 && !(he_[h0].link & kBoundaryBit))
      broken("vertex v", v, " is on the boundary but its halfedge h", h0, " is not the outgoing boundary halfedge");
    std::size_t n = 0;
    std::uint32_t h = h0;
    do {
      ++n;
      h = next(Halfedge(h ^ 1u)).idx();
    } while (h != h0 && n <= out_degree[v]);
    if (n != out_degree[v]) broken("vertex v", v, " is non-manifold: circulation reaches ", n, " of its ", out_degree[v], " edges");
  }

  // No two edges join the same pair of vertices.
  std::vector<std::uint64_t> keys;
  keys.reserve(live_e);
  for (std::uint32_t e = 0; e < nh / 2; ++e) {
    if (he_[2 * e].to == kDeleted) continue;
    const std::uint64_t a = he_[2 * e].to, b = he_[2 * e + 1].to;
    keys.push_back(std::min(a, b) << 32 | std::max(a, b));
  }
  std::sort(keys.begin(), keys.end());
  const auto dup = std::adjacent_find(keys.begin(), keys.end());
  if (dup != keys.end()) broken("two edges join vertices v", *dup >> 32, " and v", *dup & 0xFFFFFFFFu);
}

}  // namespace adm
