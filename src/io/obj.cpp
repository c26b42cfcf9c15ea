// OBJ: tinyobjloader parses; a light pre-scan of our own records the line of every v, vt
// and f statement and checks what tinyobjloader lets through silently (unparsable or
// non-finite numbers, polygons, out-of-range or zero indices), so every error names a line.
#include <tiny_obj_loader.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string_view>
#include <vector>

#include "adm/io/atomic_file.h"
#include "adm/io/mesh_io.h"
#include "mesh_io_internal.h"

namespace adm::io {

namespace {

struct ObjScan {
  std::vector<std::size_t> v_lines, vt_lines, f_lines;
  // Coordinates as parsed here by strtod (correctly rounded; tinyobjloader's own parser can
  // be off by an ulp, which would break exact round trips).
  std::vector<double> v_values, vt_values;
};

std::vector<std::string_view> tokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_double(std::string_view s, double& out) {
  const std::string tmp(s);  // strtod needs a terminated string; accepts nan/inf so we can report them
  char* end = nullptr;
  errno = 0;
  out = std::strtod(tmp.c_str(), &end);
  return end == tmp.c_str() + tmp.size() && !tmp.empty();
}

bool parse_index(std::string_view s, long long& out) {
  if (s.empty()) return false;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

/// The largest magnitude of a number on a 'vw' line (joint ids become ints in tinyobjloader).
constexpr int kMaxSkinNumber = 1 << 30;

ObjScan scan_obj(const std::string& name, const std::string& text) {
  ObjScan scan;
  std::size_t line_no = 0, pos = 0;
  // Corners of each face as (v, vt) indices, 1-based or negative; checked after the counts are known.
  // A negative index counts back from the last v (vt) before its face, not from the file's end.
  struct Ref { long long v, vt; bool has_vt; std::size_t line; long long nv_before, nt_before; };
  std::vector<Ref> refs;
  while (pos < text.size()) {
    // Lines end as tinyobjloader's safeGetline ends them: at LF, CR LF or a lone CR (a scan
    // that saw "#\rvw ..." as one comment line let through a 'vw' line that tinyobjloader
    // reads: found by fuzz_obj). So the line numbers are the same too.
    std::size_t end = text.find_first_of("\r\n", pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    if (end + 1 < text.size() && text[end] == '\r' && text[end + 1] == '\n') ++pos;
    ++line_no;
    // tinyobjloader's skin-weight extension, "vw VID JOINT WEIGHT ...", which adm ignores:
    // tinyobjloader converts each joint id to int unchecked (undefined for 1e308: found by
    // fuzz_obj), reading the whole line, a comment included. Its numbers must be small.
    if (const auto raw = tokens(line); raw.size() >= 1 && raw[0] == "vw") {
      for (std::size_t k = 1; k < raw.size(); ++k) {
        // Any numeric prefix, as tinyobjloader reads one ("1e308abc" is 1e308 to it).
        const std::string token(raw[k]);
        char* stop = nullptr;
        const double x = std::strtod(token.c_str(), &stop);
        // tinyobjloader computes mantissa * 10^exponent itself: "0e3108" is 0 * inf = NaN to it
        // (found by fuzz_obj), and a mantissa of hundreds of digits is inf. So the numbers must
        // also be short, with a small exponent.
        const std::size_t e = token.find_first_of("eE");
        const bool wild = token.size() > 32 || (e != std::string::npos && std::abs(std::strtol(token.c_str() + e + 1, nullptr, 10)) > 30);
        if (stop != token.c_str() && (wild || !(std::abs(x) <= static_cast<double>(kMaxSkinNumber))))
          throw InvalidInput(name + ":" + std::to_string(line_no) + ": 'vw' (a skin weight, which adm ignores) holds '" +
                             std::string(raw[k]) + "', beyond the " + std::to_string(kMaxSkinNumber) +
                             " its numbers may reach");
      }
    }
    const auto hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    const auto tok = tokens(line);
    if (tok.empty()) continue;
    const std::string_view kw = tok[0];
    const auto where = [&] { return name + ":" + std::to_string(line_no) + ": "; };
    if (kw == "v" || kw == "vt") {
      const std::size_t need = kw == "v" ? 3 : 2;
      if (tok.size() < need + 1)
        throw InvalidInput(where() + "'" + std::string(kw) + "' needs " + std::to_string(need) + " coordinates, got " +
                           std::to_string(tok.size() - 1));
      for (std::size_t k = 1; k < tok.size(); ++k) {
        double x = 0;
        if (!parse_double(tok[k], x))
          throw InvalidInput(where() + "'" + std::string(tok[k]) + "' is not a number");
        if (!std::isfinite(x) && k <= need)
          throw InvalidInput(where() + "non-finite coordinate '" + std::string(tok[k]) + "'");
        if (k <= need) (kw == "v" ? scan.v_values : scan.vt_values).push_back(x);
      }
      (kw == "v" ? scan.v_lines : scan.vt_lines).push_back(line_no);
    } else if (kw == "f") {
      if (tok.size() != 4)
        throw InvalidInput(where() + "face with " + std::to_string(tok.size() - 1) +
                           " vertices: adm reads triangle meshes only (triangulate the file first)");
      for (std::size_t k = 1; k < 4; ++k) {
        const std::string_view ref = tok[k];
        const auto s1 = ref.find('/');
        Ref r{0, 0, false, line_no, static_cast<long long>(scan.v_lines.size()),
              static_cast<long long>(scan.vt_lines.size())};
        const bool ok_v = parse_index(ref.substr(0, s1), r.v);
        bool ok_vt = true;
        if (s1 != std::string_view::npos) {
          const auto rest = ref.substr(s1 + 1);
          const auto s2 = rest.find('/');
          const auto vt = rest.substr(0, s2);
          if (!vt.empty()) { ok_vt = parse_index(vt, r.vt); r.has_vt = true; }
        }
        if (!ok_v || !ok_vt || r.v == 0 || (r.has_vt && r.vt == 0))
          throw InvalidInput(where() + "malformed face vertex '" + std::string(ref) + "'");
        refs.push_back(r);
      }
      scan.f_lines.push_back(line_no);
    }
  }
  // Out-of-range indices (OBJ indices are 1-based; negative ones count back from the end).
  const auto nv = static_cast<long long>(scan.v_lines.size()), nt = static_cast<long long>(scan.vt_lines.size());
  for (const Ref& r : refs) {
    const auto where = name + ":" + std::to_string(r.line) + ": ";
    if (r.v > nv || r.v < -r.nv_before)
      throw InvalidInput(where + "face refers to vertex " + std::to_string(r.v) + ", but the file has " +
                         std::to_string(r.v < 0 ? r.nv_before : nv) + (r.v < 0 ? " before it" : ""));
    if (r.has_vt && (r.vt > nt || r.vt < -r.nt_before))
      throw InvalidInput(where + "face refers to texture coordinate " + std::to_string(r.vt) +
                         ", but the file has " + std::to_string(r.vt < 0 ? r.nt_before : nt) +
                         (r.vt < 0 ? " before it" : ""));
  }
  return scan;
}

}  // namespace

Mesh read_obj(const std::filesystem::path& path, const ReadOptions& options, ReadReport* report) {
  const std::string name = path.string();
  const std::string text = detail::read_file(path);
  const ObjScan scan = scan_obj(name, text);

  tinyobj::ObjReaderConfig config;
  config.triangulate = false;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromString(text, "", config)) {
    std::string err = reader.Error();
    while (!err.empty() && err.back() == '\n') err.pop_back();
    throw InvalidInput(name + ": " + err);
  }
  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const std::size_t n_pos = attrib.vertices.size() / 3;
  const std::size_t n_tex = attrib.texcoords.size() / 2;

  // Corners in file order across shapes.
  std::vector<tinyobj::index_t> corners;
  for (const auto& shape : reader.GetShapes()) {
    for (std::size_t k = 0; k < shape.mesh.num_face_vertices.size(); ++k)
      if (shape.mesh.num_face_vertices[k] != 3)
        throw InvalidInput(name + ": a face with " + std::to_string(shape.mesh.num_face_vertices[k]) +
                           " vertices: adm reads triangle meshes only");
    corners.insert(corners.end(), shape.mesh.indices.begin(), shape.mesh.indices.end());
  }
  const std::size_t n_faces = corners.size() / 3;
  if (n_faces != scan.f_lines.size() || n_pos != scan.v_lines.size() || n_tex != scan.vt_lines.size())
    throw InvalidInput(name + ": could not be read consistently (" + std::to_string(n_faces) + " faces parsed, " +
                       std::to_string(scan.f_lines.size()) + " 'f' lines)");

  // What tinyobjloader resolved must be what the scan checked; never index out of range.
  for (std::size_t c = 0; c < corners.size(); ++c)
    if (corners[c].vertex_index < 0 || static_cast<std::size_t>(corners[c].vertex_index) >= n_pos ||
        corners[c].texcoord_index >= static_cast<long long>(n_tex))
      throw InvalidInput(name + ":" + std::to_string(scan.f_lines[c / 3]) + ": a face vertex out of range");

  bool any_vt = false, all_vt = true;
  for (std::size_t c = 0; c < corners.size(); ++c) {
    const bool has = corners[c].texcoord_index >= 0;
    any_vt = any_vt || has;
    all_vt = all_vt && has;
  }
  if (any_vt && !all_vt) {
    for (std::size_t c = 0; c < corners.size(); ++c)
      if (corners[c].texcoord_index < 0)
        throw InvalidInput(name + ":" + std::to_string(scan.f_lines[c / 3]) +
                           ": this face has no texture coordinates but others do (give every face v/vt)");
  }

  // Mesh vertices: positions, or (v, vt) pairs where a position has several vt.
  std::vector<Vec3> points;
  std::vector<Vec2> uvs;
  std::vector<std::size_t> vertex_line;  // mesh input vertex -> line of its 'v'
  std::vector<std::array<std::uint32_t, 3>> tris(n_faces);
  std::size_t seam_splits = 0;
  const auto pos_of = [&](std::size_t p) {
    return Vec3(scan.v_values[3 * p], scan.v_values[3 * p + 1], scan.v_values[3 * p + 2]);
  };
  if (!any_vt) {
    points.resize(n_pos);
    for (std::size_t p = 0; p < n_pos; ++p) points[p] = pos_of(p);
    vertex_line = scan.v_lines;
    for (std::size_t c = 0; c < corners.size(); ++c)
      tris[c / 3][c % 3] = static_cast<std::uint32_t>(corners[c].vertex_index);
  } else {
    // Positions first (so an unused position keeps its index); a position seen with a second
    // vt gets a new vertex per extra pair.
    points.resize(n_pos);
    uvs.assign(n_pos, Vec2::Zero());
    vertex_line = scan.v_lines;
    std::vector<int> first_vt(n_pos, -1);
    std::map<std::pair<int, int>, std::uint32_t> extra;
    for (std::size_t p = 0; p < n_pos; ++p) points[p] = pos_of(p);
    for (std::size_t c = 0; c < corners.size(); ++c) {
      const int p = corners[c].vertex_index, t = corners[c].texcoord_index;
      const Vec2 uv(scan.vt_values[2 * static_cast<std::size_t>(t)],
                    scan.vt_values[2 * static_cast<std::size_t>(t) + 1]);
      auto& fv = first_vt[static_cast<std::size_t>(p)];
      std::uint32_t v;
      if (fv < 0 || fv == t) {
        fv = t;
        v = static_cast<std::uint32_t>(p);
        uvs[static_cast<std::size_t>(p)] = uv;
      } else {
        auto [it, inserted] = extra.try_emplace({p, t}, static_cast<std::uint32_t>(points.size()));
        if (inserted) {
          points.push_back(pos_of(static_cast<std::size_t>(p)));
          uvs.push_back(uv);
          vertex_line.push_back(scan.v_lines[static_cast<std::size_t>(p)]);
          ++seam_splits;
        }
        v = it->second;
      }
      tris[c / 3][c % 3] = v;
    }
  }

  BuildOptions build_options;
  build_options.keep_isolated_vertices = options.keep_isolated_vertices;
  BuildReport build_report;
  Mesh mesh;
  try {
    mesh = build_mesh(points, tris, build_options, &build_report);
  } catch (const MeshInputError& e) {
    const std::size_t line = e.element() == MeshInputError::Element::kFace ? scan.f_lines.at(e.index())
                                                                           : vertex_line.at(e.index());
    throw InvalidInput(name + ":" + std::to_string(line) + ": " + e.what());
  }
  if (any_vt) {
    auto uv = mesh.add_attribute<Vertex, Vec2>("v:uv", Vec2::Zero());
    for (std::size_t i = 0; i < uvs.size(); ++i)
      if (build_report.vertex_map[i] != Vertex::kInvalidIndex) uv[Vertex(build_report.vertex_map[i])] = uvs[i];
  }
  if (report != nullptr) {
    report->isolated_vertices = build_report.isolated_vertices.size();
    report->seam_splits = seam_splits;
    report->has_uv = any_vt;
  }
  return mesh;
}

void write_obj(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options) {
  const auto uv = options.write_uv ? mesh.find_attribute<Vertex, Vec2>("v:uv") : std::nullopt;
  const std::vector<std::uint32_t> index = detail::compact_vertex_indices(mesh);
  write_atomically(path, [&](std::ostream& out) {
    char buf[160];
    out << "# written by adm: " << mesh.n_vertices() << " vertices, " << mesh.n_faces() << " triangles\n";
    for (Vertex v : mesh.vertices()) {
      const Vec3& p = mesh.point(v);
      std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", p.x(), p.y(), p.z());
      out << buf;
    }
    if (uv) {
      for (Vertex v : mesh.vertices()) {
        const Vec2& t = (*uv)[v];
        std::snprintf(buf, sizeof buf, "vt %.17g %.17g\n", t.x(), t.y());
        out << buf;
      }
    }
    for (Face f : mesh.faces()) {
      const auto vs = mesh.vertices(f);
      const unsigned a = index[vs[0].idx()] + 1, b = index[vs[1].idx()] + 1, c = index[vs[2].idx()] + 1;
      if (uv) std::snprintf(buf, sizeof buf, "f %u/%u %u/%u %u/%u\n", a, a, b, b, c, c);
      else std::snprintf(buf, sizeof buf, "f %u %u %u\n", a, b, c);
      out << buf;
    }
  });
}

}  // namespace adm::io
