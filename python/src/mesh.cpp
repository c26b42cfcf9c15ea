// adm.Mesh, its file formats and adm.rbmt (adm/mesh/mesh.h, adm/io/*.h, adm/hierarchy/rbmt.h).
#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>

#include "adm/core/check.h"
#include "adm/hierarchy/rbmt.h"
#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/svg.h"
#include "adm/mesh/build.h"
#include "bindings.h"
#include "convert.h"

namespace adm::python {

namespace {

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

// Python ints as handles: checked against the mesh, since the C++ accessors only assert.
std::uint32_t index_arg(std::int64_t i, const char* what) {
  if (i < 0 || i >= std::int64_t{0xFFFFFFFF}) throw InvalidInput(detail::concat(what, " ", i, " is out of range"));
  return static_cast<std::uint32_t>(i);
}
Vertex live_vertex(const Mesh& m, std::int64_t i) {
  const Vertex v(index_arg(i, "vertex"));
  ADM_CHECK(m.is_live(v), "vertex ", i, " is not a live vertex of the mesh (", m.vertices_size(), " slots)");
  return v;
}
Edge live_edge(const Mesh& m, std::int64_t i) {
  const Edge e(index_arg(i, "edge"));
  ADM_CHECK(m.is_live(e), "edge ", i, " is not a live edge of the mesh (", m.edges_size(), " slots)");
  return e;
}
Face live_face(const Mesh& m, std::int64_t i) {
  const Face f(index_arg(i, "face"));
  ADM_CHECK(m.is_live(f), "face ", i, " is not a live face of the mesh (", m.faces_size(), " slots)");
  return f;
}

template <class H, class Range>
py::array_t<std::uint32_t> indices(const Range& range) {
  std::vector<std::uint32_t> out;
  for (H h : range) out.push_back(h.idx());
  const auto n = static_cast<py::ssize_t>(out.size());
  return owned(std::move(out), {n});
}

Mesh read_gltf_mesh(const std::filesystem::path& path) {
  const io::GltfMesh g = io::read_gltf(path);
  std::vector<Vec3> p;
  p.reserve(g.positions.size());
  for (const auto& x : g.positions) p.push_back(x.cast<double>());
  BuildOptions options;
  options.keep_isolated_vertices = true;
  Mesh mesh;
  try {
    mesh = build_mesh(p, g.triangles, options);
  } catch (const InvalidInput& e) {
    throw InvalidInput(detail::concat(path.string(), ": ", e.what()));
  }
  if (!g.uv.empty()) {
    auto uv = mesh.add_attribute<Vertex, Vec2>("v:uv");
    for (std::size_t i = 0; i < g.uv.size(); ++i) uv[Vertex(static_cast<std::uint32_t>(i))] = g.uv[i].cast<double>();
  }
  return mesh;
}

void write_gltf_mesh(const Mesh& mesh, const std::filesystem::path& path, bool write_uv,
                     const std::optional<std::filesystem::path>& texture) {
  io::GltfMesh g;
  g.name = path.stem().string();
  std::vector<std::uint32_t> index(mesh.vertices_size(), Vertex::kInvalidIndex);
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  std::uint32_t next = 0;
  for (Vertex v : mesh.vertices()) {
    index[v.idx()] = next++;
    g.positions.push_back(mesh.point(v).cast<float>());
    if (uv && write_uv) g.uv.push_back((*uv)[v].cast<float>());
  }
  for (Face f : mesh.faces()) {
    const auto t = mesh.vertices(f);
    g.triangles.push_back({index[t[0].idx()], index[t[1].idx()], index[t[2].idx()]});
  }
  if (texture) {
    ADM_CHECK(!g.uv.empty(), path.string(), ": a texture needs (u,v) coordinates (the mesh has no \"v:uv\")");
    std::ifstream in(*texture, std::ios::binary);
    if (!in) throw IOError(detail::concat(texture->string(), ": cannot open the texture"));
    g.texture_png.assign(std::istreambuf_iterator<char>(in), {});
  }
  io::write_gltf(path, g);
}

}  // namespace

void bind_mesh(py::module_& m) {
  py::class_<Mesh> cls(m, "Mesh", R"doc(
An index-based half-edge triangle mesh with boundary, built to be mutated by the stellar
operators (edge split / edge weld, face split / face weld) [GVV §4.1]. The C++ class adm::Mesh
(include/adm/mesh/mesh.h).

Elements are plain ints: vertex, edge, face and halfedge indices into the mesh's arrays; the two
halves of edge e are halfedges 2e and 2e + 1. Deleted elements keep their slots (has_garbage)
until garbage_collection() compacts the arrays; to_arrays() and write() skip them, numbering
the live vertices in index order.

Positions are "v:point"; texture coordinates in (u,v) are the attribute "v:uv" (the `uv`
of from_arrays / to_arrays). Operators that create a vertex take its position; other vertex
attributes (uv included) get their defaults, as in C++.

Errors: ValueError (adm.InvalidInput) for invalid input, with the C++ message; OSError
(adm.IOError) when a file cannot be read or written; RuntimeError (adm.TopologyError) from
validate() for a broken invariant.)doc");

  cls.def(py::init<>(), "An empty mesh.")
      .def_static("from_arrays", &mesh_from_arrays, py::arg("V"), py::arg("F"), py::arg("uv") = py::none(),
                  R"doc(
Builds a mesh from #V positions V (N, 3) and #F counter-clockwise triangles F (M, 3) of vertex
indices, with optional (u,v) coordinates uv (N, 2) stored as "v:uv". Vertex i is row i of V
(vertices no triangle uses are kept, isolated); face i is triangle i, its vertices in order.

Arrays are converted to float64 / uint32 (copies); F must have an integer dtype.
Raises ValueError naming the argument and the element for: a wrong shape or dtype, an index out
of range, a non-finite coordinate, a degenerate triangle (a repeated vertex), a non-manifold
edge (shared by more than two triangles), inconsistent orientation (two triangles with the same
directed edge), a non-manifold vertex (a bow-tie). O(V + F log(max valence)).)doc")
      .def("to_arrays", &mesh_arrays, R"doc(
The live mesh as (V, F, uv): V (N, 3) float64 positions, F (M, 3) uint32 triangles
counter-clockwise starting with each face's first halfedge's source, uv (N, 2) float64 or None
when the mesh has no "v:uv". Live vertices are numbered in index order (as write() numbers
them), so without garbage row i is vertex i. New arrays, copies of the mesh's data (the mesh
stores half-edges, not these arrays): changing them does not change the mesh.)doc")
      .def_static(
          "read",
          [](const std::filesystem::path& path, bool keep_isolated_vertices) {
            py::gil_scoped_release release;
            const std::string ext = lower_extension(path);
            if (ext == ".glb" || ext == ".gltf") return read_gltf_mesh(path);
            io::ReadOptions options;
            options.keep_isolated_vertices = keep_isolated_vertices;
            return io::read_mesh(path, options);
          },
          py::arg("path"), py::arg("keep_isolated_vertices") = false, R"doc(
Reads a mesh file, by extension (case-insensitive): Wavefront .obj (v, vt, f), .ply (ASCII or
binary little-endian), glTF 2.0 .glb / .gltf (the first primitive of the first mesh).
Texture coordinates become "v:uv". In OBJ a vertex is a (v, vt) pair: a position used with
several texture coordinates (a UV seam) becomes one vertex per pair. Vertices no face uses are
dropped unless keep_isolated_vertices (OBJ, PLY).
Raises OSError if the file cannot be opened; ValueError naming the file and the line or element
for malformed or non-manifold input. Releases the GIL.)doc")
      .def(
          "write",
          [](const Mesh& self, const std::filesystem::path& path, bool ascii, bool write_uv,
             std::optional<std::filesystem::path> texture, std::optional<std::string> space) {
            py::gil_scoped_release release;
            const std::string ext = lower_extension(path);
            if (ext == ".glb" || ext == ".gltf") return write_gltf_mesh(self, path, write_uv, texture);
            ADM_CHECK(!texture, path.string(), ": texture= applies to glTF files (.glb, .gltf)");
            if (ext == ".svg") {
              io::SvgOptions options;
              const std::string s = space.value_or(self.has_attribute<Vertex>("v:uv") ? "uv" : "xy");
              if (s == "uv") options.space = io::SvgOptions::Space::kUV;
              else if (s == "xy") options.space = io::SvgOptions::Space::kXY;
              else if (s == "xz") options.space = io::SvgOptions::Space::kXZ;
              else if (s == "yz") options.space = io::SvgOptions::Space::kYZ;
              else throw InvalidInput(detail::concat("space '", s, "': expected uv, xy, xz or yz"));
              return io::write_svg(self, path, options);
            }
            ADM_CHECK(!space, path.string(), ": space= applies to SVG files");
            io::WriteOptions options;
            options.ply_encoding = ascii ? io::PlyEncoding::kAscii : io::PlyEncoding::kBinaryLittleEndian;
            options.write_uv = write_uv;
            io::write_mesh(self, path, options);
          },
          py::arg("path"), py::kw_only(), py::arg("ascii") = false, py::arg("write_uv") = true,
          py::arg("texture") = py::none(), py::arg("space") = py::none(), R"doc(
Writes the mesh, atomically (a temporary file renamed into place: a failed write never
leaves a truncated file), by extension: .obj; .ply (binary little-endian, or ASCII with
ascii=True); glTF 2.0 .glb / .gltf (32-bit floats; texture= a PNG file embedded as the
base-colour texture, which needs "v:uv"); .svg, a wireframe in space= "uv" (the default when
the mesh has "v:uv"), "xy", "xz" or "yz". "v:uv" is written when present unless write_uv=False.
Deleted elements are skipped. Raises ValueError for an unknown extension or bad options,
OSError if writing fails. Releases the GIL.)doc")
      .def(
          "info",
          [](const Mesh& self) {
            py::dict d;
            d["vertices"] = self.n_vertices();
            d["edges"] = self.n_edges();
            d["faces"] = self.n_faces();
            d["boundary_loops"] = self.n_boundary_loops();
            d["euler_characteristic"] = self.euler_characteristic();
            d["closed"] = self.is_closed();
            d["has_uv"] = self.has_attribute<Vertex>("v:uv");
            d["has_garbage"] = self.has_garbage();
            d["memory_bytes"] = self.memory_bytes();
            d["vertex_attributes"] = self.attribute_names<Vertex>();
            d["face_attributes"] = self.attribute_names<Face>();
            return d;
          },
          R"doc(
Counts and topology as a dict: vertices, edges, faces (live), boundary_loops,
euler_characteristic (V - E + F), closed, has_uv, has_garbage, memory_bytes (heap bytes held),
vertex_attributes and face_attributes (their names).)doc")
      .def("validate", &Mesh::validate, R"doc(
Checks every half-edge invariant; raises RuntimeError (adm.TopologyError) naming the first one
broken and the element. O(E log E).)doc")
      .def("copy", [](const Mesh& self) { return Mesh(self); }, "A deep copy (connectivity and attributes).")
      .def("__copy__", [](const Mesh& self) { return Mesh(self); })
      .def("__deepcopy__", [](const Mesh& self, py::dict) { return Mesh(self); }, py::arg("memo"))
      .def_property_readonly("n_vertices", &Mesh::n_vertices, "Live vertices.")
      .def_property_readonly("n_edges", &Mesh::n_edges, "Live edges.")
      .def_property_readonly("n_faces", &Mesh::n_faces, "Live faces.")
      .def_property_readonly("n_halfedges", &Mesh::n_halfedges, "Live halfedges (2 per edge).")
      .def_property_readonly("has_garbage", &Mesh::has_garbage,
                             "True if some elements are deleted (garbage_collection() would renumber).")
      .def_property_readonly("has_uv", [](const Mesh& self) { return self.has_attribute<Vertex>("v:uv"); },
                             "True if the mesh has (u,v) coordinates (\"v:uv\").")
      .def("__repr__",
           [](const Mesh& self) {
             return detail::concat("<adm.Mesh: ", self.n_vertices(), " vertices, ", self.n_edges(), " edges, ",
                                   self.n_faces(), " faces", self.has_attribute<Vertex>("v:uv") ? ", uv" : "", ">");
           })
      // ---- elements and queries
      .def("vertices", [](const Mesh& self) { return indices<Vertex>(self.vertices()); },
           "The live vertex indices (a new uint32 array).")
      .def("edges", [](const Mesh& self) { return indices<Edge>(self.edges()); }, "The live edge indices.")
      .def("faces", [](const Mesh& self) { return indices<Face>(self.faces()); }, "The live face indices.")
      .def(
          "face_vertices",
          [](const Mesh& self, std::int64_t f) {
            const auto t = self.vertices(live_face(self, f));
            return py::make_tuple(t[0].idx(), t[1].idx(), t[2].idx());
          },
          py::arg("f"), "f's vertices counter-clockwise, starting with the source of its first halfedge.")
      .def(
          "edge_vertices",
          [](const Mesh& self, std::int64_t e) {
            const auto t = self.vertices(live_edge(self, e));
            return py::make_tuple(t[0].idx(), t[1].idx());
          },
          py::arg("e"), "The endpoints of e: from and to vertex of its halfedge 2e.")
      .def(
          "find_edge",
          [](const Mesh& self, std::int64_t a, std::int64_t b) -> py::object {
            const Edge e = self.find_edge(live_vertex(self, a), live_vertex(self, b));
            if (!e.is_valid()) return py::none();
            return py::int_(e.idx());
          },
          py::arg("a"), py::arg("b"), "The edge between vertices a and b, or None. O(valence of a).")
      .def("valence", [](const Mesh& self, std::int64_t v) { return self.valence(live_vertex(self, v)); },
           py::arg("v"), "Number of edges at v (0 for an isolated vertex).")
      .def("is_boundary_vertex", [](const Mesh& self, std::int64_t v) { return self.is_boundary(live_vertex(self, v)); },
           py::arg("v"), "True if v lies on the boundary (isolated vertices do not).")
      .def("is_boundary_edge", [](const Mesh& self, std::int64_t e) { return self.is_boundary(live_edge(self, e)); },
           py::arg("e"), "True if either half of e is a boundary halfedge.")
      .def(
          "point", [](const Mesh& self, std::int64_t v) { return points_array({self.point(live_vertex(self, v))}, true); },
          py::arg("v"), "The position of v, a new (3,) array.")
      .def(
          "set_point", [](Mesh& self, std::int64_t v, py::handle p) { self.point(live_vertex(self, v)) = as_vec3(p, "p"); },
          py::arg("v"), py::arg("p"), "Moves v to p (3,).")
      // ---- stellar operators
      .def("can_edge_split", [](const Mesh& self, std::int64_t e) { return e >= 0 && self.can_edge_split(Edge(index_arg(e, "edge"))); },
           py::arg("e"), "True for a live edge (splitting never breaks a triangle mesh) unless the mesh is full.")
      .def(
          "edge_split",
          [](Mesh& self, std::int64_t e, py::handle p) {
            const Edge edge = live_edge(self, e);
            ADM_CHECK(self.can_edge_split(edge), "edge ", e, " cannot be split (the mesh is full)");
            const Vertex w = p.is_none() ? self.edge_split(edge) : self.edge_split(edge, as_vec3(p, "p"));
            return w.idx();
          },
          py::arg("e"), py::arg("p") = py::none(), R"doc(
Stellar edge split: inserts a new vertex m at p (default: the edge's midpoint) on edge e and joins
it to the opposite vertices: an interior edge's 2 faces become 4, a boundary edge's face
becomes 2. O(1). Returns m, whose first outgoing halfedge points to the endpoint a of halfedge
2e (the parent the 4-8 hierarchy relies on). Every other element keeps its index; the split's
two faces are reused for children. New vertex attributes (uv included) get their defaults.
Inverse: edge_weld(m). Raises ValueError for an edge that is not live.)doc")
      .def("can_edge_weld", [](const Mesh& self, std::int64_t v) { return v >= 0 && self.is_live(Vertex(index_arg(v, "vertex"))) && self.can_edge_weld(Vertex(index_arg(v, "vertex"))); },
           py::arg("w"), R"doc(
True if w can be welded: w is live, interior of valence 4 or boundary of valence 3 (2 faces),
its neighbours a = to_vertex(halfedge(w)) and b (two steps around its star) are not already
joined, and for interior w the other two neighbours differ.)doc")
      .def(
          "edge_weld",
          [](Mesh& self, std::int64_t w) {
            const Vertex v = live_vertex(self, w);
            ADM_CHECK(self.can_edge_weld(v), "vertex ", w, " cannot be welded (see can_edge_weld)");
            return self.edge_weld(v).idx();
          },
          py::arg("w"), R"doc(
Stellar edge weld, the inverse of edge_split: removes w and joins its neighbours a and b,
turning w's 4 (boundary: 2) faces into 2 (1). For a vertex made by edge_split this restores
the mesh exactly (indices, incidences, attributes). Returns the halfedge a->b.
Raises ValueError unless can_edge_weld(w) (checked in full here).)doc")
      .def("can_face_split", [](const Mesh& self, std::int64_t f) { return f >= 0 && self.can_face_split(Face(index_arg(f, "face"))); },
           py::arg("f"), "True for a live face when the mesh is not full.")
      .def(
          "face_split",
          [](Mesh& self, std::int64_t f, py::handle p) {
            const Face face = live_face(self, f);
            ADM_CHECK(self.can_face_split(face), "face ", f, " cannot be split (the mesh is full)");
            return (p.is_none() ? self.face_split(face) : self.face_split(face, as_vec3(p, "p"))).idx();
          },
          py::arg("f"), py::arg("p") = py::none(), R"doc(
Stellar face split 1 -> 3: inserts m at p (default: the centroid) inside f = (A, B, C) and joins
it to the corners; f is reused as (A, B, m), new faces (B, C, m) and (C, A, m). O(1). Returns m.
Inverse: face_weld(m).)doc")
      .def("can_face_weld", [](const Mesh& self, std::int64_t v) { return v >= 0 && self.is_live(Vertex(index_arg(v, "vertex"))) && self.can_face_weld(Vertex(index_arg(v, "vertex"))); },
           py::arg("m"), "True if m is an interior vertex of valence 3 whose removal leaves a new triangle.")
      .def(
          "face_weld",
          [](Mesh& self, std::int64_t w) {
            const Vertex v = live_vertex(self, w);
            ADM_CHECK(self.can_face_weld(v), "vertex ", w, " cannot be face-welded (see can_face_weld)");
            return self.face_weld(v).idx();
          },
          py::arg("m"), R"doc(
Stellar face weld, the inverse of face_split: removes m and merges its 3 faces into one, which is
returned. For a vertex made by face_split this restores the mesh exactly. Raises ValueError
unless can_face_weld(m).)doc")
      .def(
          "garbage_collection",
          [](Mesh& self) {
            GarbageCollectionMaps maps = self.garbage_collection();
            py::dict d;
            const auto nv = static_cast<py::ssize_t>(maps.vertices.size());
            const auto ne = static_cast<py::ssize_t>(maps.edges.size());
            const auto nf = static_cast<py::ssize_t>(maps.faces.size());
            d["vertices"] = owned(std::move(maps.vertices), {nv});
            d["edges"] = owned(std::move(maps.edges), {ne});
            d["faces"] = owned(std::move(maps.faces), {nf});
            return d;
          },
          R"doc(
Removes deleted elements, compacting every array and attribute in order. Invalidates every
index; returns the maps {"vertices", "edges", "faces"}: map[old] = new, or 0xFFFFFFFF for a
deleted element. O(V + E + F).)doc");

  py::class_<RbmtReport>(m, "RbmtReport", "What adm.rbmt() did (adm/hierarchy/rbmt.h, RbmtReport).")
      .def_readonly("vertices_in", &RbmtReport::vertices_in)
      .def_readonly("faces_in", &RbmtReport::faces_in)
      .def_readonly("vertices_out", &RbmtReport::vertices_out)
      .def_readonly("faces_out", &RbmtReport::faces_out)
      .def_readonly("interior_splits", &RbmtReport::interior_splits)
      .def_readonly("boundary_splits", &RbmtReport::boundary_splits)
      .def_readonly("face_splits", &RbmtReport::face_splits)
      .def_readonly("already_rbmt", &RbmtReport::already_rbmt, "The input was already a union of blocks.")
      .def_readonly("algorithm", &RbmtReport::algorithm)
      .def_readonly("optimal", &RbmtReport::optimal, "No face needed a 1 -> 3 split (F' = 2F): provably minimal.")
      .def("to_dict",
           [](const RbmtReport& r) {
             py::dict d;
             d["vertices_in"] = r.vertices_in;
             d["faces_in"] = r.faces_in;
             d["vertices_out"] = r.vertices_out;
             d["faces_out"] = r.faces_out;
             d["interior_splits"] = r.interior_splits;
             d["boundary_splits"] = r.boundary_splits;
             d["face_splits"] = r.face_splits;
             d["already_rbmt"] = r.already_rbmt;
             d["algorithm"] = r.algorithm;
             d["optimal"] = r.optimal;
             return d;
           })
      .def("__repr__", [](const RbmtReport& r) {
        return detail::concat("<adm.RbmtReport: ", r.faces_in, " -> ", r.faces_out, " faces, ", r.interior_splits,
                              " interior + ", r.boundary_splits, " boundary edge splits, ", r.face_splits,
                              " face splits (", r.algorithm, ")>");
      });

  m.def(
      "rbmt",
      [](const Mesh& mesh, const std::string& method, std::size_t clique_limit) {
        RbmtOptions options;
        if (method == "matching") options.method = RbmtMethod::kMatching;
        else if (method == "greedy") options.method = RbmtMethod::kGreedy;
        else throw InvalidInput(detail::concat("method '", method, "': expected 'matching' or 'greedy'"));
        options.clique_limit = clique_limit;
        RbmtReport report;
        Mesh copy = mesh;
        Mesh out;
        {
          py::gil_scoped_release release;
          out = to_rbmt(std::move(copy), options, &report);
        }
        return py::make_tuple(std::move(out), report);
      },
      py::arg("mesh"), py::arg("method") = "matching", py::arg("clique_limit") = 3000, R"doc(
Converts a manifold, oriented triangle mesh into RBMT form (a union of basic blocks, the base of
a 4-8 hierarchy [GVV §4.2, §5.1]) and returns (new_mesh, report: adm.RbmtReport); `mesh` is not
changed. Both methods split a set of edges no two of which share a face, then split every face
no split touched 1 -> 3: with k interior, b boundary and u face splits, F' = 4k + 2b + 3u.
method="matching" (Edmonds' maximum matching: F' within 3 of the minimum) or "greedy" (edges
by decreasing length, as the paper's library). Edge lengths in (u,v) when the mesh has "v:uv".
New vertices interpolate positions and (u,v). A mesh already in RBMT form is returned as it is
(report.already_rbmt). Raises ValueError for a degenerate or flipped (u,v) triangle. Releases
the GIL.)doc");
}

}  // namespace adm::python
