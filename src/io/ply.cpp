// PLY (Turk's polygon file format). Debian ships no maintained PLY library for C++, so the
// reader and writer are ours: ASCII, binary little-endian (and big-endian on reading), any
// scalar property types, unknown elements and properties skipped.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <string_view>
#include <vector>

#include "adm/io/atomic_file.h"
#include "adm/io/mesh_io.h"
#include "mesh_io_internal.h"

namespace adm::io {

namespace {

enum class Type { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

std::optional<Type> parse_type(std::string_view s) {
  if (s == "char" || s == "int8") return Type::kInt8;
  if (s == "uchar" || s == "uint8") return Type::kUInt8;
  if (s == "short" || s == "int16") return Type::kInt16;
  if (s == "ushort" || s == "uint16") return Type::kUInt16;
  if (s == "int" || s == "int32") return Type::kInt32;
  if (s == "uint" || s == "uint32") return Type::kUInt32;
  if (s == "float" || s == "float32") return Type::kFloat32;
  if (s == "double" || s == "float64") return Type::kFloat64;
  return std::nullopt;
}

std::size_t type_size(Type t) {
  switch (t) {
    case Type::kInt8: case Type::kUInt8: return 1;
    case Type::kInt16: case Type::kUInt16: return 2;
    case Type::kInt32: case Type::kUInt32: case Type::kFloat32: return 4;
    case Type::kFloat64: return 8;
  }
  return 0;
}

bool is_integer_type(Type t) { return t != Type::kFloat32 && t != Type::kFloat64; }

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUInt8;
};

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> properties;
  std::size_t header_line = 0;
};

enum class Encoding { kAscii, kBinaryLittle, kBinaryBig };

struct Header {
  Encoding encoding = Encoding::kAscii;
  std::vector<Element> elements;
  std::size_t data_offset = 0;  // byte offset of the first data byte
  std::size_t lines = 0;        // number of header lines
};

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

Header parse_header(const std::string& name, const std::string& data) {
  Header h;
  std::size_t pos = 0, line_no = 0;
  bool saw_format = false;
  const auto fail = [&](const std::string& msg) -> void {
    throw InvalidInput(name + ":" + std::to_string(line_no) + ": " + msg);
  };
  for (;;) {
    if (pos >= data.size()) {
      line_no = std::max<std::size_t>(line_no, 1);
      fail("the header has no 'end_header'");
    }
    std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) end = data.size();
    const std::string_view line(data.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    const auto tok = split_ws(line);
    if (line_no == 1) {
      if (tok.size() != 1 || tok[0] != "ply") fail("not a PLY file (the first line must be 'ply')");
      continue;
    }
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() != 3) fail("malformed 'format' line");
      if (tok[1] == "ascii") h.encoding = Encoding::kAscii;
      else if (tok[1] == "binary_little_endian") h.encoding = Encoding::kBinaryLittle;
      else if (tok[1] == "binary_big_endian") h.encoding = Encoding::kBinaryBig;
      else fail("unknown format '" + std::string(tok[1]) + "'");
      if (tok[2] != "1.0") fail("unsupported PLY version '" + std::string(tok[2]) + "'");
      saw_format = true;
    } else if (tok[0] == "element") {
      if (tok.size() != 3) fail("malformed 'element' line (expected: element NAME COUNT)");
      Element e;
      e.name = std::string(tok[1]);
      e.header_line = line_no;
      const std::string count(tok[2]);
      char* endp = nullptr;
      const unsigned long long n = std::strtoull(count.c_str(), &endp, 10);
      if (endp != count.c_str() + count.size() || count.empty() || count[0] == '-')
        fail("element '" + e.name + "' has an invalid count '" + count + "'");
      if (n > (1ull << 31)) fail("element '" + e.name + "' count " + count + " is too large");
      e.count = static_cast<std::size_t>(n);
      h.elements.push_back(std::move(e));
    } else if (tok[0] == "property") {
      if (h.elements.empty()) fail("'property' before any 'element'");
      Property p;
      if (tok.size() == 5 && tok[1] == "list") {
        const auto ct = parse_type(tok[2]), it = parse_type(tok[3]);
        if (!ct || !it) fail("unknown type in list property '" + std::string(tok[4]) + "'");
        if (!is_integer_type(*ct)) fail("list property '" + std::string(tok[4]) + "' has a non-integer count type");
        p.is_list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        const auto t = parse_type(tok[1]);
        if (!t) fail("unknown property type '" + std::string(tok[1]) + "'");
        p.type = *t;
        p.name = std::string(tok[2]);
      } else {
        fail("malformed 'property' line");
      }
      h.elements.back().properties.push_back(std::move(p));
    } else if (tok[0] == "end_header") {
      if (!saw_format) fail("the header has no 'format' line");
      h.data_offset = std::min(pos, data.size());
      h.lines = line_no;
      return h;
    } else {
      fail("unknown header keyword '" + std::string(tok[0]) + "'");
    }
  }
}

/// Reads property values record by record, in either encoding, with positions for messages.
class Cursor {
 public:
  Cursor(const std::string& name, const std::string& data, const Header& header)
      : name_(name), data_(data), enc_(header.encoding), pos_(header.data_offset), line_(header.lines) {}

  void begin_record(const Element& e, std::size_t index) {
    element_ = &e;
    index_ = index;
    if (enc_ == Encoding::kAscii) {
      // One record per line; skip blank lines.
      for (;;) {
        if (pos_ >= data_.size()) fail("unexpected end of file");
        std::size_t end = data_.find('\n', pos_);
        if (end == std::string::npos) end = data_.size();
        const std::string_view line(data_.data() + pos_, end - pos_);
        pos_ = end + 1;
        ++line_;
        tokens_ = split_ws(line);
        next_token_ = 0;
        if (!tokens_.empty()) break;
      }
    }
  }
  void end_record() {
    if (enc_ == Encoding::kAscii && next_token_ != tokens_.size())
      fail("the record has " + std::to_string(tokens_.size() - next_token_) + " values too many");
  }
  double read(Type t) {
    if (enc_ == Encoding::kAscii) {
      if (next_token_ >= tokens_.size()) fail("the record has too few values");
      const std::string tok(tokens_[next_token_++]);
      char* end = nullptr;
      const double x = std::strtod(tok.c_str(), &end);
      if (end != tok.c_str() + tok.size()) fail("'" + tok + "' is not a number");
      if (is_integer_type(t) && std::isfinite(x) && x != std::floor(x)) fail("'" + tok + "' is not an integer");
      return x;
    }
    const std::size_t n = type_size(t);
    if (pos_ + n > data_.size()) fail("unexpected end of file");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    const bool swap = (enc_ == Encoding::kBinaryBig) == (std::endian::native == std::endian::little);
    if (swap) std::reverse(b, b + n);
    switch (t) {
      case Type::kInt8: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
      case Type::kUInt8: return b[0];
      case Type::kInt16: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      case Type::kUInt16: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      case Type::kInt32: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      case Type::kUInt32: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      case Type::kFloat32: { float v; std::memcpy(&v, b, 4); return static_cast<double>(v); }
      case Type::kFloat64: { double v; std::memcpy(&v, b, 8); return v; }
    }
    return 0;
  }
  /// "file:line" for ASCII, "file: element 'face' record 12" for binary.
  [[nodiscard]] std::string where() const {
    if (enc_ == Encoding::kAscii) return name_ + ":" + std::to_string(line_);
    return name_ + ": element '" + (element_ ? element_->name : std::string("?")) + "' record " + std::to_string(index_);
  }
  [[nodiscard]] std::size_t line() const { return line_; }
  [[noreturn]] void fail(const std::string& msg) const { throw InvalidInput(where() + ": " + msg); }

 private:
  const std::string& name_;
  const std::string& data_;
  Encoding enc_;
  std::size_t pos_;
  std::size_t line_;
  const Element* element_ = nullptr;
  std::size_t index_ = 0;
  std::vector<std::string_view> tokens_;
  std::size_t next_token_ = 0;
};

int find_property(const Element& e, std::initializer_list<std::string_view> names) {
  for (std::string_view n : names)
    for (std::size_t i = 0; i < e.properties.size(); ++i)
      if (e.properties[i].name == n && !e.properties[i].is_list) return static_cast<int>(i);
  return -1;
}

}  // namespace

Mesh read_ply(const std::filesystem::path& path, const ReadOptions& options, ReadReport* report) {
  const std::string name = path.string();
  const std::string data = detail::read_file(path);
  const Header header = parse_header(name, data);

  const Element* vertex_el = nullptr;
  const Element* face_el = nullptr;
  for (const Element& e : header.elements) {
    if (e.name == "vertex") vertex_el = &e;
    if (e.name == "face") face_el = &e;
  }
  if (vertex_el == nullptr) throw InvalidInput(name + ": the header declares no 'vertex' element");
  const int ix = find_property(*vertex_el, {"x"}), iy = find_property(*vertex_el, {"y"}),
            iz = find_property(*vertex_el, {"z"});
  if (ix < 0 || iy < 0 || iz < 0)
    throw InvalidInput(name + ":" + std::to_string(vertex_el->header_line) +
                       ": element 'vertex' needs scalar properties x, y and z");
  const int iu = find_property(*vertex_el, {"u", "s", "texture_u", "texture_s"});
  const int iv = find_property(*vertex_el, {"v", "t", "texture_v", "texture_t"});
  const bool has_uv = iu >= 0 && iv >= 0;
  int ifaces = -1;
  if (face_el != nullptr) {
    for (std::size_t i = 0; i < face_el->properties.size(); ++i) {
      const Property& p = face_el->properties[i];
      if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) ifaces = static_cast<int>(i);
    }
    if (ifaces < 0)
      throw InvalidInput(name + ":" + std::to_string(face_el->header_line) +
                         ": element 'face' needs a list property 'vertex_indices'");
  }

  std::vector<Vec3> points;
  std::vector<Vec2> uvs;
  std::vector<std::array<std::uint32_t, 3>> tris;
  std::vector<std::size_t> vertex_line, face_line;
  const bool ascii = header.encoding == Encoding::kAscii;
  // A header may announce any count (up to 2^31): each record takes at least a byte of the data
  // (a binary record its scalars' and list counts' bytes, an ASCII record a token per property
  // and the spaces between them), so a count the rest of the file cannot hold is refused before
  // anything is allocated for it.
  const std::size_t data_bytes = data.size() - header.data_offset;
  for (const Element& e : header.elements) {
    std::size_t record_bytes = 0;  // binary: the scalars and list counts
    for (const Property& p : e.properties) record_bytes += type_size(p.is_list ? p.count_type : p.type);
    if (ascii) record_bytes = e.properties.empty() ? 1 : 2 * e.properties.size() - 1;  // tokens, separated
    record_bytes = std::max<std::size_t>(record_bytes, 1);
    if (e.count > data_bytes / record_bytes)
      throw InvalidInput(name + ":" + std::to_string(e.header_line) + ": element '" + e.name + "' announces " +
                         std::to_string(e.count) + " records of at least " + std::to_string(record_bytes) +
                         " byte(s), more than the " + std::to_string(data_bytes) + " bytes after the header");
  }
  Cursor cur(name, data, header);
  for (const Element& e : header.elements) {
    const bool is_v = &e == vertex_el, is_f = &e == face_el;
    if (is_v) { points.reserve(e.count); if (has_uv) uvs.reserve(e.count); }
    if (is_f) tris.reserve(e.count);
    for (std::size_t r = 0; r < e.count; ++r) {
      cur.begin_record(e, r);
      double xyz[3] = {0, 0, 0}, uv[2] = {0, 0};
      std::array<std::uint32_t, 3> tri{};
      for (std::size_t pi = 0; pi < e.properties.size(); ++pi) {
        const Property& p = e.properties[pi];
        if (p.is_list) {
          const double n = cur.read(p.count_type);
          // An ASCII count is parsed as a double: one beyond any count type's range (2^32 - 1)
          // is refused before it is converted (3.2e74 reached the cast, UB: found by fuzz_ply).
          if (!std::isfinite(n) || n < 0 || n > 4294967295.0) cur.fail("invalid list length");
          const auto count = static_cast<std::size_t>(n);
          const bool faces_here = is_f && static_cast<int>(pi) == ifaces;
          if (faces_here && count != 3)
            cur.fail("a face with " + std::to_string(count) + " vertices: adm reads triangle meshes only");
          for (std::size_t k = 0; k < count; ++k) {
            const double x = cur.read(p.type);
            if (faces_here) {
              if (!std::isfinite(x) || x < 0 || x > 4294967294.0) cur.fail("invalid vertex index " + std::to_string(x));
              tri[k] = static_cast<std::uint32_t>(x);
            }
          }
        } else {
          const double x = cur.read(p.type);
          if (is_v) {
            const int i = static_cast<int>(pi);
            if (i == ix) xyz[0] = x;
            else if (i == iy) xyz[1] = x;
            else if (i == iz) xyz[2] = x;
            else if (has_uv && i == iu) uv[0] = x;
            else if (has_uv && i == iv) uv[1] = x;
          }
        }
      }
      cur.end_record();
      if (is_v) {
        points.emplace_back(xyz[0], xyz[1], xyz[2]);
        if (has_uv) {
          if (!std::isfinite(uv[0]) || !std::isfinite(uv[1])) cur.fail("non-finite texture coordinate");
          uvs.emplace_back(uv[0], uv[1]);
        }
        vertex_line.push_back(cur.line());
      }
      if (is_f) {
        tris.push_back(tri);
        face_line.push_back(cur.line());
      }
    }
  }

  BuildOptions build_options;
  build_options.keep_isolated_vertices = options.keep_isolated_vertices;
  BuildReport build_report;
  Mesh mesh;
  try {
    mesh = build_mesh(points, tris, build_options, &build_report);
  } catch (const MeshInputError& e) {
    const bool is_face = e.element() == MeshInputError::Element::kFace;
    const std::string where = ascii ? name + ":" + std::to_string(is_face ? face_line.at(e.index()) : vertex_line.at(e.index()))
                                    : name + ": element '" + (is_face ? "face" : "vertex") + "' record " + std::to_string(e.index());
    throw InvalidInput(where + ": " + e.what());
  }
  if (has_uv) {
    auto uva = mesh.add_attribute<Vertex, Vec2>("v:uv", Vec2::Zero());
    for (std::size_t i = 0; i < uvs.size(); ++i)
      if (build_report.vertex_map[i] != Vertex::kInvalidIndex) uva[Vertex(build_report.vertex_map[i])] = uvs[i];
  }
  if (report != nullptr) {
    report->isolated_vertices = build_report.isolated_vertices.size();
    report->seam_splits = 0;
    report->has_uv = has_uv;
  }
  return mesh;
}

void write_ply(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options) {
  const auto uv = options.write_uv ? mesh.find_attribute<Vertex, Vec2>("v:uv") : std::nullopt;
  const std::vector<std::uint32_t> index = detail::compact_vertex_indices(mesh);
  const bool ascii = options.ply_encoding == PlyEncoding::kAscii;
  write_atomically(path, [&](std::ostream& out) {
    out << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\n"
        << "comment written by adm\n"
        << "element vertex " << mesh.n_vertices() << "\n"
        << "property double x\nproperty double y\nproperty double z\n";
    if (uv) out << "property double u\nproperty double v\n";
    out << "element face " << mesh.n_faces() << "\n"
        << "property list uchar int vertex_indices\nend_header\n";
    if (ascii) {
      char buf[200];
      for (Vertex v : mesh.vertices()) {
        const Vec3& p = mesh.point(v);
        int n = std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g", p.x(), p.y(), p.z());
        if (uv) n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), " %.17g %.17g", (*uv)[v].x(), (*uv)[v].y());
        out << buf << "\n";
      }
      for (Face f : mesh.faces()) {
        const auto vs = mesh.vertices(f);
        out << "3 " << index[vs[0].idx()] << " " << index[vs[1].idx()] << " " << index[vs[2].idx()] << "\n";
      }
    } else {
      static_assert(std::endian::native == std::endian::little, "the binary PLY writer assumes a little-endian host");
      std::vector<char> buf;
      buf.reserve(mesh.n_vertices() * 40 + mesh.n_faces() * 13);
      const auto put = [&](const void* p, std::size_t n) {
        const char* c = static_cast<const char*>(p);
        buf.insert(buf.end(), c, c + n);
      };
      for (Vertex v : mesh.vertices()) {
        put(mesh.point(v).data(), 3 * sizeof(double));
        if (uv) put((*uv)[v].data(), 2 * sizeof(double));
      }
      for (Face f : mesh.faces()) {
        const auto vs = mesh.vertices(f);
        const unsigned char three = 3;
        put(&three, 1);
        for (Vertex v : vs) {
          const auto i = static_cast<std::int32_t>(index[v.idx()]);
          put(&i, 4);
        }
      }
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    }
  });
}

}  // namespace adm::io
