// Typed 32-bit element handles of the half-edge mesh. A handle is an index into the mesh's
// arrays; handles of different kinds do not convert into each other. The invalid handle
// holds 0xFFFFFFFF. Handles order, hash and print ("v12", "h3", "e7", "f0").
#pragma once

#include <compare>
#include <cstdint>
#include <functional>
#include <ostream>

namespace adm {

namespace detail {
struct VertexTag { static constexpr char prefix = 'v'; };
struct HalfedgeTag { static constexpr char prefix = 'h'; };
struct EdgeTag { static constexpr char prefix = 'e'; };
struct FaceTag { static constexpr char prefix = 'f'; };
}  // namespace detail

template <class Tag>
class Handle {
 public:
  using index_type = std::uint32_t;
  static constexpr index_type kInvalidIndex = 0xFFFFFFFFu;

  constexpr Handle() noexcept = default;
  constexpr explicit Handle(index_type index) noexcept : idx_(index) {}

  /// The index of the element in the mesh's arrays.
  [[nodiscard]] constexpr index_type idx() const noexcept { return idx_; }
  [[nodiscard]] constexpr bool is_valid() const noexcept { return idx_ != kInvalidIndex; }
  constexpr explicit operator bool() const noexcept { return is_valid(); }

  constexpr auto operator<=>(const Handle&) const noexcept = default;

  friend std::ostream& operator<<(std::ostream& os, Handle h) {
    if (!h.is_valid()) return os << Tag::prefix << "<invalid>";
    return os << Tag::prefix << h.idx_;
  }

 private:
  index_type idx_ = kInvalidIndex;
};

using Vertex = Handle<detail::VertexTag>;
using Halfedge = Handle<detail::HalfedgeTag>;
using Edge = Handle<detail::EdgeTag>;
using Face = Handle<detail::FaceTag>;

/// The two halves of an edge are 2e and 2e + 1, so twin(h) = h ^ 1 and edge(h) = h >> 1.
[[nodiscard]] constexpr Halfedge twin(Halfedge h) noexcept { return Halfedge(h.idx() ^ 1u); }
[[nodiscard]] constexpr Edge edge(Halfedge h) noexcept { return Edge(h.idx() >> 1); }
/// The i-th half (i = 0 or 1) of edge e.
[[nodiscard]] constexpr Halfedge halfedge(Edge e, unsigned i = 0) noexcept {
  return Halfedge((e.idx() << 1) | (i & 1u));
}

}  // namespace adm

template <class Tag>
struct std::hash<adm::Handle<Tag>> {
  std::size_t operator()(adm::Handle<Tag> h) const noexcept { return std::hash<std::uint32_t>{}(h.idx()); }
};
