// The face case study: data, base mesh, muscles, identities, retargeting [GVV §3.4, §5.1, §6].
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/core/planar.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adm/face/face_surface.h"
#include "adm/hierarchy/hierarchy.h"
#include "adm/mesh/build.h"
#include "support/small_batches.h"

namespace adm::face {
namespace {

const FaceData& data() {
  static const FaceData d = load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  return d;
}

// Coarse geometry images keep the suite fast; nothing below depends on their resolution.
const FaceModels& models() {
  static const FaceModels m = build_face_models(data(), {.geometry_image = 128});
  return m;
}

std::vector<double> q_with(const Model& m, std::initializer_list<std::pair<const char*, double>> values) {
  std::vector<double> q = m.defaults();
  for (const auto& [name, value] : values) q[m.parameter(name)] = value;
  return q;
}

// (u,v) points strictly inside the open face mesh (barycentric in random open triangles).
std::vector<Vec2> random_face_points(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<Vec2> out;
  const auto& tris = data().open_triangles;
  while (out.size() < n) {
    const auto& t = tris[rng() % tris.size()];
    double a = u01(rng), b = u01(rng);
    if (a + b > 1) a = 1 - a, b = 1 - b;
    out.push_back(data().uv[t[0]] + a * (data().uv[t[1]] - data().uv[t[0]]) + b * (data().uv[t[2]] - data().uv[t[0]]));
  }
  return out;
}

TEST(FaceData, ThreeRegisteredPeopleAndTheHolesOfNoticeMd) {
  const FaceData& d = data();
  ASSERT_EQ(d.identities.size(), 3u);
  EXPECT_EQ(d.uv.size(), 468u);
  EXPECT_EQ(d.triangles.size(), 898u);
  EXPECT_EQ(d.open_triangles.size(), 852u);  // 898 - 14 - 14 - 18
  const Mesh open = build_mesh(d.identities[0].positions, d.open_triangles);
  EXPECT_EQ(open.n_boundary_loops(), 4u);  // silhouette, mouth, two eyes
  const auto loops = d.hole_loops();
  ASSERT_EQ(loops.size(), 4u);
  EXPECT_EQ(loops[0].size(), 36u);
  EXPECT_EQ(loops[1].size(), 20u);
  EXPECT_EQ(loops[2].size(), 16u);
  EXPECT_EQ(loops[3].size(), 16u);
  EXPECT_FALSE(d.identity("astronaut").texture.empty());
  EXPECT_THROW((void)d.identity("nobody"), InvalidInput);
  EXPECT_THROW((void)d.region("ears"), InvalidInput);
  EXPECT_THROW((void)load_face_data("/nonexistent/face"), IOError);
}

TEST(FaceBaseMesh, ValidRbmtWithTheMouthAndEyesAsHolesAndNoInvertedTriangle) {
  const BaseMesh greedy = face_base_mesh(data(), {.method = RbmtMethod::kGreedy});
  const BaseMesh matching = face_base_mesh(data(), {.method = RbmtMethod::kMatching});
  for (const BaseMesh* b : {&greedy, &matching}) {
    const Mesh& t = b->triangulation;
    EXPECT_LE(t.n_vertices(), 400u);  // "a few hundred or fewer"
    EXPECT_EQ(b->report.holes, 3u);
    EXPECT_EQ(b->report.feature_points + b->report.fill_points, t.n_vertices());
    EXPECT_NO_THROW(t.validate());
    // The boundary: the silhouette and three holes, whose vertices are exactly the data's loops.
    for (const Mesh* m : {&t, &b->rbmt}) {
      EXPECT_EQ(m->n_boundary_loops(), 4u);
      const auto uv = *m->find_attribute<Vertex, Vec2>("v:uv");
      std::size_t boundary_vertices = 0;
      for (const auto& loop : m->boundary_loops()) boundary_vertices += loop.size();
      if (m == &t) {
        EXPECT_EQ(boundary_vertices, 36u + 20 + 16 + 16);
      }
      for (Face f : m->faces()) {  // no (u,v) triangle inverted or degenerate
        const auto v = m->vertices(f);
        const Vec2 a = uv[v[0]], bb = uv[v[1]], c = uv[v[2]];
        const double area2 = (bb - a).x() * (c - a).y() - (bb - a).y() * (c - a).x();
        EXPECT_GT(area2, 0) << "face " << f.idx();
      }
      // Hole interiors are not covered: the centre of each hole's loop is in no triangle.
    }
    const auto& r = b->report.rbmt;
    EXPECT_EQ(r.faces_out, 4 * r.interior_splits + 2 * r.boundary_splits + 3 * r.face_splits);
    EXPECT_EQ(r.vertices_out, r.vertices_in + r.interior_splits + r.boundary_splits + r.face_splits);
    EXPECT_EQ(r.faces_in, t.n_faces());
    EXPECT_EQ(r.faces_out, b->rbmt.n_faces());
    Hierarchy h(b->rbmt);
    EXPECT_NO_THROW(h.validate_hierarchy());
  }
  EXPECT_LE(matching.rbmt.n_faces(), greedy.rbmt.n_faces());
  // The holes are holes: no triangle of the base contains the middle of the mouth or an eye.
  const auto uv = *greedy.triangulation.find_attribute<Vertex, Vec2>("v:uv");
  const auto loops = data().hole_loops();
  for (std::size_t k = 1; k < loops.size(); ++k) {
    Vec2 centre = Vec2::Zero();
    for (std::uint32_t v : loops[k]) centre += data().uv[v];
    centre /= double(loops[k].size());
    for (Face f : greedy.triangulation.faces()) {
      const auto v = greedy.triangulation.vertices(f);
      const auto side = [&](const Vec2& a, const Vec2& b) {
        return (b - a).x() * (centre - a).y() - (b - a).y() * (centre - a).x();
      };
      const bool in = side(uv[v[0]], uv[v[1]]) > 0 && side(uv[v[1]], uv[v[2]]) > 0 && side(uv[v[2]], uv[v[0]]) > 0;
      EXPECT_FALSE(in) << "hole " << k << " covered by face " << f.idx();
    }
  }
  // Deterministic.
  const BaseMesh again = face_base_mesh(data(), {.method = RbmtMethod::kGreedy});
  EXPECT_EQ(again.rbmt.n_faces(), greedy.rbmt.n_faces());
  for (Vertex v : again.rbmt.vertices()) EXPECT_EQ(again.rbmt.point(v), greedy.rbmt.point(v));
  EXPECT_THROW((void)face_base_mesh(data(), {.fill_spacing = 0}), InvalidInput);
}

TEST(FaceMuscles, SmallBatchesOfEveryFieldAreEvalBitForBit) {
  // The contour criterion evaluates the muscles by batches inside small triangles
  // (FalloffField::eval_batch culls what cannot matter in a batch's box): the shipped fields,
  // the jaw's 16-gon and its wall along the mouth's slit included.
  const FaceMuscles& m = models().muscles;
  std::vector<const FalloffField*> fields{m.jaw_weight.get()};
  for (const Muscle& muscle : m.muscles) fields.push_back(muscle.field.get());
  unsigned seed = 31;
  for (const FalloffField* f : fields) {
    std::vector<Vec2> features = f->region().points;
    for (const auto& wall : f->options().barriers) features.insert(features.end(), wall.begin(), wall.end());
    test::expect_small_batches_match(*f, seed++, 3000, features);
  }
}

TEST(FaceMuscles, EveryFieldIsExactlyZeroBeyondItsRadiusAndLeftMirrorsRight) {
  const FaceMuscles& m = models().muscles;
  ASSERT_EQ(m.muscles.size(), 6u);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0, 1);
  for (std::size_t i = 0; i < m.muscles.size(); ++i) {
    const FalloffField& f = *m.muscles[i].field;
    std::size_t outside = 0;
    for (int k = 0; k < 4000; ++k) {
      const Vec2 p(u01(rng), u01(rng));
      if (f.distance(p) >= f.radius()) {
        ++outside;
        EXPECT_EQ(f.eval(p), Vec3::Zero()) << m.muscles[i].parameter;
      } else {
        EXPECT_GT(f.weight(p), 0);
      }
    }
    EXPECT_GT(outside, 1000u) << m.muscles[i].parameter << " should be local";
  }
  // Pairs: *_right then *_left, mirror images in (u,v): F_left(1 - u, v) = mirror(F_right(u, v)).
  for (std::size_t i = 0; i + 1 < m.muscles.size(); i += 2) {
    ASSERT_EQ(m.muscles[i].parameter.substr(m.muscles[i].parameter.size() - 6), "_right");
    ASSERT_EQ(m.muscles[i + 1].parameter.substr(m.muscles[i + 1].parameter.size() - 5), "_left");
    for (int k = 0; k < 2000; ++k) {
      const Vec2 p(u01(rng), u01(rng));
      const Vec3 r = m.muscles[i].field->eval(p);
      const Vec3 l = m.muscles[i + 1].field->eval(Vec2(1 - p.x(), p.y()));
      EXPECT_NEAR(l.x(), -r.x(), 1e-12);
      EXPECT_NEAR(l.y(), r.y(), 1e-12);
      EXPECT_NEAR(l.z(), r.z(), 1e-12);
    }
  }
  // The jaw's weight is symmetric too.
  for (int k = 0; k < 2000; ++k) {
    const Vec2 p(u01(rng), u01(rng));
    EXPECT_NEAR(m.jaw_weight->weight(p), m.jaw_weight->weight(Vec2(1 - p.x(), p.y())), 1e-12);
  }
}

TEST(FaceMuscles, EachMovesWhatItShouldAndNothingElse) {
  const Model& m = *models().variant("canonical").model;
  const FaceData& d = data();
  const auto move = [&](const char* parameter, std::uint32_t v) {
    return Vec3(m.eval(q_with(m, {{parameter, 1}}), d.uv[v]) - m.eval(m.defaults(), d.uv[v]));
  };
  const std::uint32_t chin = 152, forehead = 10, brow_r = 105, brow_l = 334, corner_r = 61, corner_l = 291,
                      upper_lip = 0, lower_lip = 17, nose = 1, temple_r = 21;
  // Jaw: the chin and the lower lip go down; the forehead, the nose and the upper lip stay.
  EXPECT_LT(move("jaw_open", chin).y(), -1.0);
  EXPECT_LT(move("jaw_open", lower_lip).y(), -1.0);
  EXPECT_EQ(move("jaw_open", forehead), Vec3::Zero());
  EXPECT_EQ(move("jaw_open", nose), Vec3::Zero());
  EXPECT_LT(move("jaw_open", upper_lip).norm(), 0.02);
  EXPECT_LT(move("jaw_open", 13).norm(), 0.1 * move("jaw_open", 14).norm());  // inner lips across the slit
  // Brow raise: lifts its brow, not the other one, not the chin.
  EXPECT_GT(move("brow_raise_right", brow_r).y(), 0.5);
  EXPECT_EQ(move("brow_raise_right", brow_l), Vec3::Zero());
  EXPECT_EQ(move("brow_raise_right", chin), Vec3::Zero());
  EXPECT_GT(move("brow_raise_left", brow_l).y(), 0.5);
  // Smile: the lip corner goes toward its temple (up and out), the other corner stays.
  const Vec3 s = move("smile_right", corner_r);
  const Vec3 toward = (d.identities[0].positions[temple_r] - d.identities[0].positions[corner_r]).normalized();
  EXPECT_GT(s.norm(), 0.8);
  EXPECT_GT(s.normalized().dot(toward), 0.99);
  EXPECT_EQ(move("smile_right", corner_l), Vec3::Zero());
  EXPECT_EQ(move("smile_left", forehead), Vec3::Zero());
  // Stretch: the corner goes outward (-x on the right), not up much.
  const Vec3 st = move("stretch_right", corner_r);
  EXPECT_LT(st.x(), -0.5);
  EXPECT_LT(std::abs(st.y()), 0.2 * std::abs(st.x()));
  EXPECT_EQ(move("stretch_right", corner_l), Vec3::Zero());
}

// The contour-adapted face of adm demo's Figure 2 (its thresholds), at rest: its vertices land
// on the mouth's slit (the boundary splits there) and near it.
const AdaptiveModel& contour_face() {
  static const std::unique_ptr<AdaptiveModel> am = [] {
    AdaptOptions options;
    options.max_level = 6;
    options.max_faces = 400'000;
    auto m = std::make_unique<AdaptiveModel>(models().variant("hopper").model, face_base_mesh(data()).rbmt,
                                             contour_criterion({1e-3, 0, 0.1, 2}), options);
    m->adapt();
    return m;
  }();
  return *am;
}

TEST(FaceMuscles, TheOpenJawMovesEachLipWithItsOwnSideAndTearsNoTriangleNearTheMouth) {
  const Model& m = *models().variant("hopper").model;
  const FaceMuscles& mu = models().muscles;
  const std::vector<double> q0 = m.defaults(), q1 = q_with(m, {{"jaw_open", 1}});
  // The share of the jaw's rotation a point follows: its displacement over the displacement a
  // full turn (weight 1) would give it there (the same rest point, the same axis: exactly
  // sin(w a / 2) / sin(a / 2) for weight w and the largest angle a).
  const auto share = [&](const Vec2& t) {
    const Vec3 rest = m.eval(q0, t);
    const Vec3 full = mu.jaw_centre + Eigen::AngleAxisd(mu.jaw_max_radians, mu.jaw_axis) * (rest - mu.jaw_centre);
    return (m.eval(q1, t) - rest).norm() / (full - rest).norm();
  };
  const auto ring = [&](const char* name) {
    std::vector<Vec2> r;
    for (std::uint32_t v : data().region(name)) r.push_back(data().uv[v]);
    return r;
  };
  const std::vector<Vec2> upper = ring("lipsUpperInner"), lower = ring("lipsLowerInner");
  const auto distance = [](const std::vector<Vec2>& polyline, const Vec2& t) {
    double d = 1e300;
    for (std::size_t i = 0; i + 1 < polyline.size(); ++i)
      d = std::min(d, (detail::nearest_on_segment(t, polyline[i], polyline[i + 1]) - t).norm());
    return d;
  };
  // The upper ring's v at u (a function of u between the corners).
  const auto upper_v = [&](double u) {
    for (std::size_t i = 0; i + 1 < upper.size(); ++i)
      if (upper[i].x() <= u && u <= upper[i + 1].x())
        return upper[i].y() + (u - upper[i].x()) / (upper[i + 1].x() - upper[i].x()) * (upper[i + 1].y() - upper[i].y());
    return upper.back().y();
  };
  const Vec2 corner_r = upper.front(), corner_l = upper.back();
  ASSERT_EQ(corner_r, lower.front());
  ASSERT_EQ(corner_l, lower.back());
  const auto cm_to_corner = [&](const Vec2& t) {
    return std::min((t - corner_r).cwiseProduct(kCmPerUV).norm(), (t - corner_l).cwiseProduct(kCmPerUV).norm());
  };
  // The corners follow the jaw part way, by design (docs/face.md): the upper lip beside them
  // less, the lower lip more.
  const double corner = std::max(share(corner_r), share(corner_l));
  ASSERT_GT(corner, 0.3);
  ASSERT_LT(corner, 0.95);

  const Mesh& mesh = contour_face().mesh();
  const auto uv = *mesh.find_attribute<Vertex, Vec2>("v:uv");
  // The inner upper lip's vertices of the mesh by u, with their shares (the corners included).
  std::map<double, double> upper_rim{{corner_r.x(), share(corner_r)}, {corner_l.x(), share(corner_l)}};
  for (Vertex v : mesh.vertices())
    if (distance(upper, uv[v]) < 1e-9) upper_rim[uv[v].x()] = share(uv[v]);
  std::size_t n_upper = 0, n_lower = 0, n_above = 0;
  for (Vertex v : mesh.vertices()) {
    const Vec2 t = uv[v];
    const bool on_upper = distance(upper, t) < 1e-9, on_lower = distance(lower, t) < 1e-9;
    if (on_upper && on_lower) continue;  // a corner
    const double s = share(t);
    const bool far = cm_to_corner(t) > 1.0;
    if (on_upper) {
      // The inner upper lip: still, but for the corners' pull.
      ++n_upper;
      EXPECT_TRUE(mesh.is_boundary(v)) << "vertex " << v.idx();
      EXPECT_LE(s, corner + 1e-9) << "upper lip vertex " << v.idx() << " at " << t.transpose();
      if (far) {
        EXPECT_LT(s, 0.05) << "upper lip vertex " << v.idx() << " at " << t.transpose();
      }
    } else if (on_lower) {
      // The inner lower lip: the jaw's motion.
      ++n_lower;
      EXPECT_GE(s, corner - 1e-9) << "lower lip vertex " << v.idx() << " at " << t.transpose();
      if (far) {
        EXPECT_GT(s, 0.95) << "lower lip vertex " << v.idx() << " at " << t.transpose();
      }
    } else if (t.x() > corner_r.x() && t.x() < corner_l.x() && t.y() > upper_v(t.x())) {
      // Above the slit, on the upper lip and up to the nose: no more than the inner upper lip
      // below it, whose vertices on either side of its u bound it (the way around the slit's
      // wall only grows upward, and toward the middle).
      ++n_above;
      const auto right = upper_rim.upper_bound(t.x());
      const double bound = std::max(right->second, std::prev(right)->second);
      EXPECT_LE(s, bound + 1e-9) << "vertex " << v.idx() << " above the slit at " << t.transpose();
    }
  }
  EXPECT_GT(n_upper, 20u);  // the contour strategy refines the slit
  EXPECT_GT(n_lower, 20u);
  EXPECT_GT(n_above, 100u);

  // No sliver: within 4 cm of the mouth no edge of a triangle grows more than 6 times (the
  // lips part at the corners and the jaw pulls the cheeks, which stretches edges about 4
  // times; a vertex following the other lip would move the jaw's 2.6 cm against neighbours a
  // few millimetres away).
  const Vec2 mouth = (corner_r + corner_l) / 2;
  std::size_t near = 0;
  for (Face f : mesh.faces()) {
    const auto t = mesh.vertices(f);
    bool in = false;
    for (Vertex v : t) in = in || (uv[v] - mouth).cwiseProduct(kCmPerUV).norm() < 4;
    if (!in) continue;
    ++near;
    for (std::size_t k = 0; k < 3; ++k) {
      const Vec2 a = uv[t[k]], b = uv[t[(k + 1) % 3]];
      const double before = (m.eval(q0, a) - m.eval(q0, b)).norm(), after = (m.eval(q1, a) - m.eval(q1, b)).norm();
      EXPECT_LT(after, 6 * before) << "face " << f.idx() << " edge " << a.transpose() << " - " << b.transpose();
    }
  }
  EXPECT_GT(near, 500u);
}

// The surface with the vertices at the same position made one (the cavity's first ring is the
// mouth's rim again): a mesh, which build_mesh checks is manifold and consistently oriented.
Mesh welded(const FaceSurface& s, std::size_t n_triangles) {
  std::map<std::array<double, 3>, std::uint32_t> at;
  std::vector<std::uint32_t> id(s.positions.size());
  std::vector<Vec3> points;
  for (std::size_t i = 0; i < s.positions.size(); ++i) {
    const auto [it, added] = at.try_emplace({s.positions[i].x(), s.positions[i].y(), s.positions[i].z()},
                                            static_cast<std::uint32_t>(points.size()));
    if (added) points.push_back(s.positions[i]);
    id[i] = it->second;
  }
  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (std::size_t f = 0; f < n_triangles; ++f)
    triangles.push_back({id[s.triangles[f][0]], id[s.triangles[f][1]], id[s.triangles[f][2]]});
  return build_mesh(points, triangles);
}

double uv_area(const std::vector<Vec2>& polygon) {
  double a = 0;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) a += detail::cross2(polygon[j], polygon[i]);
  return std::abs(a) / 2;
}

TEST(FaceSurface, ClosesTheEyesLikeTheDataAndLinesTheMouthWithACavityTheJawCarries) {
  const FaceOpenings openings = face_openings(data());
  const Model& m = *models().variant("hopper").model;
  const Mesh& rest = contour_face().mesh();
  const FaceSurface s = face_surface(rest, openings);

  // The mesh first, unchanged: its live vertices in index order, its faces in index order.
  ASSERT_EQ(s.mesh_vertices, rest.n_vertices());
  ASSERT_EQ(s.mesh_triangles, rest.n_faces());
  ASSERT_EQ(s.positions.size(), s.uv.size());
  ASSERT_EQ(s.positions.size(), s.colours.size());
  ASSERT_EQ(s.triangles.size(), s.mesh_triangles + s.eye_triangles + s.cavity_triangles);
  const auto uv = *rest.find_attribute<Vertex, Vec2>("v:uv");
  std::vector<Vertex> vertex_of;
  for (Vertex v : rest.vertices()) vertex_of.push_back(v);
  for (std::size_t i = 0; i < s.mesh_vertices; ++i) {
    EXPECT_EQ(s.positions[i], rest.point(vertex_of[i]));
    EXPECT_EQ(s.uv[i], uv[vertex_of[i]]);
    EXPECT_EQ(s.colours[i], Vec3::Ones());
  }
  std::size_t f = 0;
  for (Face face : rest.faces()) {
    const auto t = rest.vertices(face);
    for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(vertex_of[s.triangles[f][k]], t[k]);
    ++f;
  }

  // The eyes: triangles over the mesh's vertices only, counter-clockwise in (u,v) like the
  // mesh's, covering each eye's hole exactly (their (u,v) areas add up to the hole's).
  double eye_area = 0;
  for (std::size_t k = s.mesh_triangles; k < s.mesh_triangles + s.eye_triangles; ++k) {
    const auto& t = s.triangles[k];
    for (std::uint32_t i : t) ASSERT_LT(i, s.mesh_vertices);
    const double a2 = detail::cross2(s.uv[t[1]] - s.uv[t[0]], s.uv[t[2]] - s.uv[t[0]]);
    EXPECT_GT(a2, -1e-15) << "eye triangle " << k;  // slivers along the rim's straight runs: about 0
    eye_area += a2 / 2;
  }
  EXPECT_NEAR(eye_area, uv_area(openings.right_eye) + uv_area(openings.left_eye), 1e-9);
  // With them the face has no eye holes: the silhouette and the mouth are its boundary.
  EXPECT_EQ(welded(s, s.mesh_triangles + s.eye_triangles).n_boundary_loops(), 2u);
  // The cavity hangs from the mouth's rim: with it the shown face is a disk bounded by the
  // silhouette alone, manifold and consistently oriented.
  const Mesh whole = welded(s, s.triangles.size());
  EXPECT_EQ(whole.n_boundary_loops(), 1u);
  EXPECT_EQ(whole.euler_characteristic(), 1);
  // Behind the lips, inside the opening seen from the front, dark; its first ring is the rim.
  Eigen::AlignedBox3d rim;
  for (const auto& loop : rest.boundary_loops()) {
    Eigen::AlignedBox3d b;
    bool mouth = true;
    for (Halfedge h : loop) {
      b.extend(rest.point(rest.from_vertex(h)));
      mouth = mouth && (uv[rest.from_vertex(h)] - Vec2(0.5, 0.306)).norm() < 0.1;
    }
    if (mouth) rim = b;
  }
  ASSERT_FALSE(rim.isEmpty());
  double deepest = 1e300;
  for (std::size_t i = s.mesh_vertices; i < s.positions.size(); ++i) {
    const Vec3& p = s.positions[i];
    EXPECT_GE(p.x(), rim.min().x() - 1e-9);
    EXPECT_LE(p.x(), rim.max().x() + 1e-9);
    EXPECT_GE(p.y(), rim.min().y() - 1e-9);
    EXPECT_LE(p.y(), rim.max().y() + 1e-9);
    EXPECT_LE(p.z(), rim.max().z() + 1e-9);
    EXPECT_LT(s.colours[i].maxCoeff(), 0.75) << "cavity vertex " << i;
    deepest = std::min(deepest, p.z());
  }
  EXPECT_LT(deepest, rim.min().z() - 0.5);  // a pocket, not a film across the opening

  // The same mesh posed with the jaw open: the same lists, the cavity moved with the lips.
  Mesh open = rest;
  const std::vector<double> q1 = q_with(m, {{"jaw_open", 1}});
  for (Vertex v : open.vertices()) open.point(v) = m.eval(q1, uv[v]);
  const FaceSurface o = face_surface(open, openings);
  ASSERT_EQ(o.positions.size(), s.positions.size());
  EXPECT_EQ(o.triangles, s.triangles);
  EXPECT_EQ(o.colours, s.colours);
  EXPECT_EQ(welded(o, o.triangles.size()).n_boundary_loops(), 1u);
  // The jaw carries the cavity: its lowest point follows the lower lip down.
  double low_rest = 1e300, low_open = 1e300;
  for (std::size_t i = s.mesh_vertices; i < s.positions.size(); ++i) {
    low_rest = std::min(low_rest, s.positions[i].y());
    low_open = std::min(low_open, o.positions[i].y());
  }
  EXPECT_LT(low_open, low_rest - 1.0);

  // Options: the bare mesh; errors.
  const FaceSurface bare = face_surface(rest, openings, {.close_eyes = false, .mouth_cavity = false});
  EXPECT_EQ(bare.positions.size(), rest.n_vertices());
  EXPECT_EQ(bare.triangles.size(), rest.n_faces());
  EXPECT_THROW((void)face_surface(rest, openings, {.cavity_rings = 0}), InvalidInput);
  EXPECT_THROW((void)face_surface(rest, openings, {.cavity_colour = Vec3(0, 2, 0)}), InvalidInput);
  FaceOpenings elsewhere = openings;
  for (Vec2& p : elsewhere.mouth) p.y() += 0.1;
  EXPECT_THROW((void)face_surface(rest, elsewhere), InvalidInput);
  EXPECT_NO_THROW((void)face_surface(rest, elsewhere, {.mouth_cavity = false}));
}

TEST(FaceRetargeting, TheSameParametersMoveEveryPersonByTheSameFieldValue) {
  const FaceModels& fm = models();
  const auto points = random_face_points(300, 3);
  for (const Muscle& muscle : fm.muscles.muscles) {
    for (const FaceVariant& v : fm.variants) {
      const Model& m = *v.model;
      for (const Vec2& p : points) {
        const Vec3 moved = m.eval(q_with(m, {{muscle.parameter.c_str(), 0.7}}), p) - m.eval(m.defaults(), p);
        const Vec3 expected = 0.7 * muscle.field->eval(p);  // identity-independent
        EXPECT_LT((moved - expected).norm(), 1e-12) << v.name << " " << muscle.parameter;
      }
    }
  }
  // The jaw is the same rotation about the same hinge for everyone.
  const FaceMuscles& mu = fm.muscles;
  for (const FaceVariant& v : fm.variants) {
    const Model& m = *v.model;
    for (const Vec2& p : points) {
      const Vec3 rest = m.eval(m.defaults(), p);
      const double angle = 0.6 * mu.jaw_weight->eval(p).x();
      const Vec3 expected = mu.jaw_centre + Eigen::AngleAxisd(angle, mu.jaw_axis) * (rest - mu.jaw_centre);
      EXPECT_LT((m.eval(q_with(m, {{"jaw_open", 0.6}}), p) - expected).norm(), 1e-9) << v.name;
    }
  }
  // Same parameter names, in the same order, for every variant (besides the PCA's own).
  for (const FaceVariant& v : fm.variants)
    for (const std::string& name : muscle_parameters(mu)) EXPECT_NO_THROW((void)v.model->parameter(name)) << v.name;
}

TEST(FaceIdentities, RestFieldsReproduceEachPersonAndThePcaReconstructsThem) {
  const FaceModels& fm = models();
  ASSERT_EQ(fm.variants.size(), 4u);
  const Model& pca = *fm.variant("pca").model;
  const auto points = random_face_points(500, 5);
  for (std::size_t i = 0; i < 3; ++i) {
    const Model& person = *fm.variants[i].model;
    EXPECT_EQ(fm.variants[i].name, data().identities[i].name);
    std::vector<double> q = pca.defaults();
    q[pca.parameter("pca_0")] = fm.coefficients[i][0];
    q[pca.parameter("pca_1")] = fm.coefficients[i][1];
    for (const Vec2& p : points) {
      EXPECT_LT((pca.eval(q, p) - person.eval(person.defaults(), p)).norm(), 1e-9) << data().identities[i].name;
    }
  }
  // The people differ: the PCA has real variance and the coefficients are distinct.
  EXPECT_GT(fm.pca.spectrum.variance[1], 0);
  EXPECT_GT(std::abs(fm.coefficients[0][0] - fm.coefficients[1][0]) + std::abs(fm.coefficients[0][1] - fm.coefficients[1][1]), 0.1);
}

TEST(FaceIdentities, TheGeometryImageIsCloseToThePersonsMesh) {
  // At the default resolution, every vertex off the mouth's inner rings (where the closed
  // mouth's slit is thinner than the bicubic stencil) within 0.05 cm of the mesh, those within
  // 0.25 cm.
  const FaceData& d = data();
  const auto rest = rest_field(d, d.identities[2].positions, 512);
  std::set<std::uint32_t> slit(d.region("lipsUpperInner").begin(), d.region("lipsUpperInner").end());
  slit.insert(d.region("lipsLowerInner").begin(), d.region("lipsLowerInner").end());
  for (std::uint32_t v = 0; v < d.uv.size(); ++v) {
    const double e = (rest->eval(d.uv[v]) - d.identities[2].positions[v]).norm();
    EXPECT_LT(e, slit.contains(v) ? 0.25 : 0.05) << "vertex " << v;
  }
}

}  // namespace
}  // namespace adm::face
