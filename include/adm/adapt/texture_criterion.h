// Texture-driven adaptation (issue 17): refine where the texture mapped on the surface has
// detail, so that a coarse mesh shows no visible texture swimming where it matters (eyes,
// brows, lips of a face).
//
// Why it prevents swimming. A texture is fixed in (u,v); a face of the mesh carries the
// texture's (u,v) triangle by its three corners, and every point inside it is drawn where the
// face's linear interpolation of its corners puts it, not where the true surface S(u,v) is. A
// texture feature inside a coarse face therefore moves with the flat face — it slides over the
// true shape as q changes (a lip line drifts off the lip). Refining where the texture has
// gradient energy puts such features on vertices and small faces, which follow S; where the
// texture is flat the same error cannot be seen, and the mesh stays coarse.
//
// Conventions. The texture is the one the renderer maps (render.h, face_data.h): image row 0 is
// the top row, texel row (1 - v) height and column u width, so v = 0 is the image's bottom edge
// and v = 1 its top (OBJ convention, v up). Level-0 texel coordinates are x = u W, y = (1 - v)
// H; texel (i, j) (column i, image row j) is the unit square [i, i+1) x [j, j+1), centre
// (i + ½, j + ½). Areas, lengths and gradients below are in level-0 texels.
//
// The measure. Intensity I in [0, 1]: the Rec. 709 luma of 8-bit RGBA, I = (0.2126 R + 0.7152 G
// + 0.0722 B) / 255 on the stored (gamma-encoded) values; or a grey float image as given.
// Texels may be outside: those with alpha 0, and those a mask marks (texture_domain_mask():
// the texels beyond the surface's (u,v) domain, such as the black around a face's texture).
// Gradient by central differences in texels, clamped to the edge — the texel past the image's
// border, or an outside neighbour, is replaced by the texel itself, so there the difference is
// one-sided and halved:
//     g_x(i, j) = (I(i+1, j) - I(i-1, j)) / 2,   g_y likewise along the rows;
// an outside texel has no energy. (Without the mask, the edge between a face's texture and its
// background would count as detail, and the faces along the mesh's boundary would be refined
// to the texel.)
// Per-texel energy e(i, j) = g_x² + g_y² (intensity² per texel², i.e. per texel of area). The
// energy of a region is the sum of e over its texels: for a (u,v) triangle T, E(T) ≈ ∫_T |∇I|²
// dA, in intensity² (dimensionless: for a smooth image it does not depend on the texture's
// resolution, since the squared gradient per texel scales as 1/texels² and the area as texels²).
//
// The pyramid. Level 0 holds e; level l + 1 has ⌈w_l / 2⌉ x ⌈h_l / 2⌉ texels, each the sum of
// the 2 x 2 block of level l below it — at an odd size the last column (row) sums the one
// column (row) that exists: the box filter without normalisation, so every level holds the same
// total and a level-l texel holds exactly the energy of the level-0 texels of its block,
// [i 2^l, min((i+1) 2^l, W)) x [j 2^l, min((j+1) 2^l, H)). Its centre is the middle of that
// clipped block. Levels go up to 1 x 1 (1 + ⌈log2 max(W, H)⌉ of them).
// Memory: floats, 4 bytes per texel per level: 4 · 4/3 ≈ 5.3 bytes per texel of the image plus
// O(W + H) for the odd sizes' rounding up (a 512 x 512 texture: 1.4 MB; 8192 x 8192: 358 MB);
// building it takes 4 more bytes per texel for the intensity, freed on return.
//
// The query E(T) of a (u,v) triangle T with level-0 area a (texels²) and bounding box b_x x b_y:
//   - a < 4 (smaller than a 2 x 2 block): E(T) = a ρ̄, ρ̄ the mean over the 16 centroids of T's
//     4 x 4 congruent sub-triangles of the energy density ρ: e interpolated bilinearly between
//     texel centres (clamped to the border texels' values within the image, 0 outside it). A
//     triangle smaller than a texel thus gets its share of the density where it lies, not 0 or
//     a whole texel depending on whether it holds a centre.
//   - otherwise: E(T) = E_l(T), the exact sum of the level-l texels whose centres lie in T, at
//     the smallest level l at which (b_x / 2^l + 2)(b_y / 2^l + 2) <= max_texels (or the top
//     level): at most max_texels texels read and tested, whatever T's size. A centre on an edge
//     counts for one side only (the top-left rule of rasterisers), so a level's sums over the
//     triangles of a partition add up to that level's sum over the whole.
// E_l(T) differs from the level-0 sum E_0(T) only by the texels near T's edges: every level-0
// texel counted has its centre within d_l = (2^l - 1) / √2 of T (it shares a block with a
// centre inside T), and every level-0 texel whose centre is inside T farther than d_l from its
// edges is counted. With the default 256 texels a query of a large triangle reads level-l texels
// about 1/16 of the triangle's box wide, so near a feature the value carries the noise of which
// coarse texels the edges cut.
//
// The criterion's rank. r(T) = √E(T) / τ. √E is the RMS intensity gradient over T times √a: for
// a smooth image it is about the intensity variation across T (a ramp of slope g texels⁻¹ over a
// face of area a: g √a), so "refine while a face spans more than τ of intensity detail". For a
// sharp edge of contrast c and width w texels crossing a face over a length ℓ texels, E ≈ c² ℓ
// / w and √E ≈ c √(ℓ / w) (a step between two texels has w = 2: e = c²/4 on the texel either
// side of it): the faces along the edge are refined until ℓ ≈ w (τ / c)² — edges
// fainter than about τ √(w / ℓ) leave a face of length ℓ alone. (This part of the measure grows
// with the texture's resolution: a sharp edge stays a texel wide when the image doubles.)
//   refine rank of a front edge e = max over the faces that have e as subdivision edge of r;
//   simplify rank of a weldable vertex w = min over the faces its weld restores of
//     (1 - h) τ / √E (+∞ for E = 0): welded only when every restored face has √E <= (1 - h) τ.
// So after adapt() every face has √E(T) < τ unless it is at max_level (or max_faces stopped
// the refinement), and a second adapt() changes nothing. The ranks do not depend on q (the
// texture is fixed in (u,v)): invalidate() drops nothing and set_parameters() re-ranks to the
// same values. Rank scope: the faces. With AdaptiveModel::set_budget(), r is the priority (and
// √E / ((1 - h) τ) the weld cost): the faces go where the texture has the most energy.
// Cost: a rank is one query per face (≤ 2 per edge, ≤ 2 per weld), cached per face and weld
// candidate by their (u,v) corners (64 bytes per face index and 128 per vertex index).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "adm/adapt/deformable_surface.h"
#include "adm/core/types.h"

namespace adm {

/// The gradient-energy pyramid of a texture (see above). Immutable once built; queries are
/// const and safe from several threads.
class TexturePyramid {
 public:
  /// The largest width or height accepted (texels), as render::kMaxImageSide.
  static constexpr int kMaxSide = 8192;
  /// The default bound on the level-l texels a query reads.
  static constexpr std::size_t kQueryTexels = 256;

  /// From 8-bit RGBA, straight alpha, row 0 the top row: pixel (x, y) at rgba[4 (y width + x)
  /// + c] (render::Image's layout). Texels with alpha 0 are outside; so are those where
  /// `inside` (empty: no mask; else width height bytes, same layout) is 0. Cost O(W H).
  /// \throws InvalidInput if width or height is outside [1, kMaxSide], or rgba does not hold
  /// exactly 4 width height bytes, or inside is neither empty nor width height bytes.
  [[nodiscard]] static TexturePyramid from_rgba(std::span<const std::uint8_t> rgba, int width, int height,
                                                std::span<const std::uint8_t> inside = {});
  /// From a grey image of intensities (1 = white; any finite value is accepted), same layout
  /// with one value per texel: gray[y width + x]; `inside` as in from_rgba. \throws
  /// InvalidInput for sizes as from_rgba, a buffer that does not hold width height values, or
  /// a value that is not finite (naming the texel).
  [[nodiscard]] static TexturePyramid from_gray(std::span<const float> gray, int width, int height,
                                                std::span<const std::uint8_t> inside = {});

  [[nodiscard]] int width() const noexcept { return width_; }
  [[nodiscard]] int height() const noexcept { return height_; }
  /// Levels, 1 + ⌈log2 max(W, H)⌉; the last is 1 x 1.
  [[nodiscard]] int levels() const noexcept { return static_cast<int>(levels_.size()); }
  /// Size of level l: ⌈W / 2^l⌉ x ⌈H / 2^l⌉. \pre 0 <= l < levels().
  [[nodiscard]] int level_width(int l) const { return levels_[static_cast<std::size_t>(l)].width; }
  [[nodiscard]] int level_height(int l) const { return levels_[static_cast<std::size_t>(l)].height; }
  /// The energy of texel (x, y) of level l (column x, row y from the top): at level 0 e(x, y),
  /// above it the sum of e over its block. \throws InvalidInput for a level or texel out of range.
  [[nodiscard]] double texel(int l, int x, int y) const;
  /// The whole image's energy (the top level's one texel).
  [[nodiscard]] double total() const noexcept { return levels_.back().energy.front(); }
  /// (u,v) to level-0 texel coordinates (u W, (1 - v) H).
  [[nodiscard]] Vec2 texel_point(const Vec2& uv) const noexcept { return {uv.x() * width_, (1 - uv.y()) * height_}; }
  /// The density ρ at (u,v): e bilinear between level-0 texel centres, clamped to the border
  /// texels inside the image, 0 outside [0,1]².
  [[nodiscard]] double density(const Vec2& uv) const noexcept;

  /// E(T) of the (u,v) triangle uv (either orientation; 0 if degenerate), by the rule above.
  /// \throws InvalidInput for a non-finite corner or max_texels < 9.
  [[nodiscard]] double energy(const std::array<Vec2, 3>& uv, std::size_t max_texels = kQueryTexels) const;
  /// The level energy() reads for uv: -1 when it takes the small-triangle rule (a < 4).
  [[nodiscard]] int query_level(const std::array<Vec2, 3>& uv, std::size_t max_texels = kQueryTexels) const;
  /// E_l(T): the exact sum of the level-l texels whose centres are in T (top-left rule on
  /// edges). Costs O(texels of level l in T's box). \throws InvalidInput for a level out of
  /// range or a non-finite corner.
  [[nodiscard]] double level_energy(const std::array<Vec2, 3>& uv, int level) const;
  /// Bytes held by the pyramid's levels.
  [[nodiscard]] std::size_t memory_bytes() const noexcept;

 private:
  struct Level {
    int width = 0, height = 0;
    std::vector<float> energy;  // row-major, row 0 at the top
  };
  TexturePyramid(int width, int height, const std::vector<float>& intensity, std::span<const std::uint8_t> inside);
  double sum_at(int l, const std::array<Vec2, 3>& p) const;  // p in level-0 texel coordinates
  double small(const std::array<Vec2, 3>& uv, double area) const;
  int level_for(const std::array<Vec2, 3>& p, std::size_t max_texels) const;

  int width_ = 0, height_ = 0;
  std::vector<Level> levels_;
};

/// The texels of a width x height texture whose centres lie in the (u,v) domain of `uv_mesh`
/// (its faces' "v:uv" triangles, closed): 1 inside, 0 outside, row 0 at the top — the `inside`
/// of TexturePyramid's factories for a surface over that domain (e.g. the base mesh), so the
/// texture beyond the surface's boundary and holes does not count. Cost O(W H + texels of the
/// faces' boxes).
/// \throws InvalidInput for sizes as TexturePyramid, or a mesh without "v:uv".
[[nodiscard]] std::vector<std::uint8_t> texture_domain_mask(const Mesh& uv_mesh, int width, int height);

struct TextureOptions {
  /// τ, intensity (1 = black to white), > 0: refine a face while √E(T) >= τ (see above). For a
  /// smooth image, the intensity variation a face may span; for sharp edges of contrast c and
  /// width w texels (2 for a step), the faces along them come down to about w (τ / c)² texels
  /// long.
  double threshold = 0.5;
  double hysteresis = 0.1;  ///< h in [0, 1): weld when every restored face has √E <= (1 - h) τ
  /// Level-l texels a query reads at most (>= 9): more is finer at the edges of large faces.
  std::size_t max_texels = TexturePyramid::kQueryTexels;
};

/// The texture-driven criterion above, on `pyramid` (shared: several criteria or models may read
/// one pyramid). Rank scope: the faces. Name "texture".
/// \throws InvalidInput for a null pyramid, τ <= 0 or not finite, h outside [0, 1) or
/// max_texels < 9.
[[nodiscard]] std::unique_ptr<Criterion> texture_criterion(std::shared_ptr<const TexturePyramid> pyramid,
                                                           const TextureOptions& options = {});

}  // namespace adm
