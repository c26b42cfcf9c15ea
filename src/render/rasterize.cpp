#include "rasterize.h"

// Prototypes only: every entry point is called through a table filled by
// OSMesaGetProcAddress, so a program that also links libGL (whose gl* symbols would win
// the dynamic symbol lookup) still draws with OSMesa.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/osmesa.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <cfenv>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "adm/core/check.h"

namespace adm::render::internal {

namespace {

#define ADM_GL_FUNCTIONS(X)                                                                                     \
  X(glGetError) X(glGetIntegerv) X(glViewport) X(glClearColor) X(glClearDepth) X(glClear) X(glEnable)            \
  X(glDisable) X(glDepthFunc) X(glDepthMask) X(glPolygonOffset) X(glLineWidth) X(glMatrixMode) X(glLoadMatrixf)  \
  X(glEnableClientState) X(glDisableClientState) X(glVertexPointer) X(glNormalPointer) X(glTexCoordPointer)     \
  X(glColorPointer) X(glColor4f)                                                                                  \
  X(glDrawElements) X(glFinish) X(glPixelStorei) X(glGenTextures) X(glDeleteTextures) X(glBindTexture)          \
  X(glTexImage2D) X(glTexParameteri) X(glGenerateMipmap) X(glActiveTexture) X(glCreateShader) X(glShaderSource) \
  X(glCompileShader) X(glGetShaderiv) X(glGetShaderInfoLog) X(glDeleteShader) X(glCreateProgram)                \
  X(glAttachShader) X(glLinkProgram) X(glGetProgramiv) X(glGetProgramInfoLog) X(glUseProgram)                   \
  X(glGetUniformLocation) X(glUniform1i) X(glUniform1f) X(glUniform3f) X(glUniform4f)

struct Gl {
#define ADM_GL_MEMBER(name) decltype(&::name) name = nullptr;
  ADM_GL_FUNCTIONS(ADM_GL_MEMBER)
#undef ADM_GL_MEMBER
};

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error("adm::render: " + what); }

Gl load_functions() {
  Gl gl;
  // OSMESAproc is void (*)(void), which converts to any function pointer type without a
  // -Wcast-function-type warning; the entry points have the types of their prototypes.
#define ADM_GL_LOAD(name)                                                   \
  if (OSMESAproc p = OSMesaGetProcAddress(#name))                           \
    gl.name = reinterpret_cast<decltype(&::name)>(p);                       \
  else                                                                      \
    fail("OSMesa has no OpenGL entry point " #name " (Mesa too old?)");
  ADM_GL_FUNCTIONS(ADM_GL_LOAD)
#undef ADM_GL_LOAD
  return gl;
}

constexpr const char* kVertexShader = R"(#version 120
varying vec3 normal_eye;
varying vec2 uv;
varying vec3 tint;
void main() {
  normal_eye = gl_NormalMatrix * gl_Normal;
  uv = gl_MultiTexCoord0.st;
  tint = gl_Color.rgb;
  gl_Position = ftransform();
}
)";

// fill: 0 flat colour, 1 lit colour, 2 lit texture, each times the vertices' tint (white
// without colours). Orthographic camera: the view vector is +z in eye space. A back face is
// lit with its normal flipped (gl_FrontFacing), so both sides of an open mesh look alike.
constexpr const char* kFragmentShader = R"(#version 120
uniform int fill;
uniform vec4 colour;
uniform vec3 light;
uniform float ambient;
uniform float specular;
uniform sampler2D image;
varying vec3 normal_eye;
varying vec2 uv;
varying vec3 tint;
void main() {
  if (fill == 0) {
    gl_FragColor = vec4(colour.rgb * tint, 1.0);
    return;
  }
  float len = length(normal_eye);
  vec3 n = len > 1e-20 ? normal_eye / len : vec3(0.0, 0.0, 1.0);
  if (!gl_FrontFacing) n = -n;
  float diffuse = max(dot(n, light), 0.0);
  vec3 h = normalize(light + vec3(0.0, 0.0, 1.0));
  float highlight = diffuse > 0.0 ? specular * pow(max(dot(n, h), 0.0), 32.0) : 0.0;
  vec3 base = (fill == 2 ? texture2D(image, uv).rgb : colour.rgb) * tint;
  gl_FragColor = vec4(base * (ambient + (1.0 - ambient) * diffuse) + vec3(highlight), 1.0);
}
)";

const char* error_name(GLenum e) {
  switch (e) {
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY (the image or the mesh is too large for memory)";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    default: return "an unknown OpenGL error";
  }
}

// The process's one OSMesa context and what lives in it. Guarded by `mutex`.
struct Context {
  std::mutex mutex;
  OSMesaContext osmesa = nullptr;
  Gl gl;
  GLuint program = 0;
  GLint u_fill = -1, u_colour = -1, u_light = -1, u_ambient = -1, u_specular = -1, u_texture = -1;
  GLint max_viewport[2] = {0, 0};
  GLint max_texture = 0;
  GLfloat max_line_width = 1;
};

// Never destroyed: Mesa's own teardown at exit runs in an unspecified order relative to
// our static destructors, so the context stays alive (and reachable) until the process ends.
Context& the_context() {
  static auto* context = new Context;
  return *context;
}

void check_gl(const Gl& gl, const char* during) {
  const GLenum e = gl.glGetError();
  if (e != GL_NO_ERROR) fail(detail::concat("OpenGL reported ", error_name(e), " while ", during));
}

// glDrawElements of `count` primitives of `per` indices each, in chunks: the index count of
// one call is a GLsizei.
void draw_elements(const Gl& gl, GLenum mode, std::size_t per, const std::uint32_t* indices, std::size_t count) {
  constexpr std::size_t kChunk = std::size_t{1} << 24;
  for (std::size_t first = 0; first < count; first += kChunk) {
    const std::size_t n = std::min(kChunk, count - first);
    gl.glDrawElements(mode, static_cast<GLsizei>(per * n), GL_UNSIGNED_INT, indices + per * first);
  }
}

GLuint compile(const Gl& gl, GLenum kind, const char* source) {
  const GLuint shader = gl.glCreateShader(kind);
  if (shader == 0) fail("glCreateShader failed");
  gl.glShaderSource(shader, 1, &source, nullptr);
  gl.glCompileShader(shader);
  GLint ok = GL_FALSE;
  gl.glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[1024] = {};
    gl.glGetShaderInfoLog(shader, sizeof log, nullptr, log);
    gl.glDeleteShader(shader);
    fail(detail::concat("compiling the ", kind == GL_VERTEX_SHADER ? "vertex" : "fragment", " shader failed: ", log));
  }
  return shader;
}

// Called with the context current, the first time only.
void build_program(Context& c) {
  const Gl& gl = c.gl;
  const GLuint vs = compile(gl, GL_VERTEX_SHADER, kVertexShader);
  const GLuint fs = compile(gl, GL_FRAGMENT_SHADER, kFragmentShader);
  const GLuint program = gl.glCreateProgram();
  gl.glAttachShader(program, vs);
  gl.glAttachShader(program, fs);
  gl.glLinkProgram(program);
  gl.glDeleteShader(vs);
  gl.glDeleteShader(fs);
  GLint ok = GL_FALSE;
  gl.glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[1024] = {};
    gl.glGetProgramInfoLog(program, sizeof log, nullptr, log);
    fail(detail::concat("linking the shader program failed: ", log));
  }
  c.u_fill = gl.glGetUniformLocation(program, "fill");
  c.u_colour = gl.glGetUniformLocation(program, "colour");
  c.u_light = gl.glGetUniformLocation(program, "light");
  c.u_ambient = gl.glGetUniformLocation(program, "ambient");
  c.u_specular = gl.glGetUniformLocation(program, "specular");
  c.u_texture = gl.glGetUniformLocation(program, "image");
  gl.glGetIntegerv(GL_MAX_VIEWPORT_DIMS, c.max_viewport);
  gl.glGetIntegerv(GL_MAX_TEXTURE_SIZE, &c.max_texture);
  GLint line_widths[2] = {1, 1};
  gl.glGetIntegerv(GL_ALIASED_LINE_WIDTH_RANGE, line_widths);
  c.max_line_width = static_cast<GLfloat>(line_widths[1]);
  check_gl(gl, "building the shader program");
  c.program = program;
}

// Mesa may raise floating-point exceptions (division by zero in clipping, ...) that the debug
// tests trap: hold them for the scope, and discard the flags Mesa raised.
class HoldFloatingPointExceptions {
 public:
  HoldFloatingPointExceptions() { std::feholdexcept(&env_); }
  ~HoldFloatingPointExceptions() { std::fesetenv(&env_); }
  HoldFloatingPointExceptions(const HoldFloatingPointExceptions&) = delete;
  HoldFloatingPointExceptions& operator=(const HoldFloatingPointExceptions&) = delete;

 private:
  std::fenv_t env_{};
};

// Makes the context current on this thread for the scope, rendering into `buffer`.
class MakeCurrent {
 public:
  MakeCurrent(OSMesaContext osmesa, std::vector<std::uint8_t>& buffer, int width, int height) {
    if (!OSMesaMakeCurrent(osmesa, buffer.data(), GL_UNSIGNED_BYTE, width, height))
      fail(detail::concat("OSMesaMakeCurrent failed for a ", width, " x ", height, " buffer"));
  }
  ~MakeCurrent() { OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0); }
  MakeCurrent(const MakeCurrent&) = delete;
  MakeCurrent& operator=(const MakeCurrent&) = delete;
};

class Texture {
 public:
  Texture(const Gl& gl, const Image& image) : gl_(gl) {
    // Image rows grow downward and texel row (1 - v) height holds v: uploading the rows
    // bottom-up puts GL's t = 0 at v = 0, so t = v.
    const auto row = 4 * static_cast<std::size_t>(image.width);
    std::vector<std::uint8_t> flipped(image.rgba.size());
    for (std::size_t y = 0; y < static_cast<std::size_t>(image.height); ++y)
      std::copy_n(image.rgba.data() + (static_cast<std::size_t>(image.height) - 1 - y) * row, row,
                  flipped.data() + y * row);
    gl_.glGenTextures(1, &id_);
    gl_.glActiveTexture(GL_TEXTURE0);
    gl_.glBindTexture(GL_TEXTURE_2D, id_);
    gl_.glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl_.glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, image.width, image.height, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                     flipped.data());
    gl_.glGenerateMipmap(GL_TEXTURE_2D);
    gl_.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    gl_.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    gl_.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    gl_.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  }
  ~Texture() {
    gl_.glBindTexture(GL_TEXTURE_2D, 0);
    gl_.glDeleteTextures(1, &id_);
  }
  Texture(const Texture&) = delete;
  Texture& operator=(const Texture&) = delete;

 private:
  const Gl& gl_;
  GLuint id_ = 0;
};

void draw(Context& c, const DrawList& f) {
  const Gl& gl = c.gl;
  // A call that threw half-way may have left state behind (arrays pointing at freed memory,
  // the depth mask off): set every state this pass relies on.
  gl.glDisableClientState(GL_VERTEX_ARRAY);
  gl.glDisableClientState(GL_NORMAL_ARRAY);
  gl.glDisableClientState(GL_TEXTURE_COORD_ARRAY);
  gl.glDisableClientState(GL_COLOR_ARRAY);
  gl.glDisable(GL_POLYGON_OFFSET_FILL);
  gl.glDepthMask(GL_TRUE);
  gl.glViewport(0, 0, f.width, f.height);
  gl.glClearColor(f.background.r, f.background.g, f.background.b, f.background.a);
  gl.glClearDepth(1.0);
  gl.glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  gl.glDisable(GL_CULL_FACE);
  gl.glDisable(GL_BLEND);
  gl.glDisable(GL_DITHER);
  if (f.depth_test) {
    gl.glEnable(GL_DEPTH_TEST);
    gl.glDepthFunc(GL_LEQUAL);
  } else {
    gl.glDisable(GL_DEPTH_TEST);
  }
  gl.glMatrixMode(GL_PROJECTION);
  gl.glLoadMatrixf(f.projection.data());
  gl.glMatrixMode(GL_MODELVIEW);
  gl.glLoadMatrixf(f.modelview.data());

  gl.glUseProgram(c.program);
  gl.glUniform3f(c.u_light, f.light[0], f.light[1], f.light[2]);
  gl.glUniform1f(c.u_ambient, f.ambient);
  gl.glUniform1f(c.u_specular, f.specular);
  gl.glUniform1i(c.u_texture, 0);

  gl.glEnableClientState(GL_VERTEX_ARRAY);
  gl.glVertexPointer(f.vertex_size, GL_FLOAT, 0, f.vertices);
  if (f.fill != Fill::kFlat) {
    gl.glEnableClientState(GL_NORMAL_ARRAY);
    gl.glNormalPointer(GL_FLOAT, 0, f.normals);
  }
  if (f.fill == Fill::kLitTextured) {
    gl.glEnableClientState(GL_TEXTURE_COORD_ARRAY);
    gl.glTexCoordPointer(2, GL_FLOAT, 0, f.uv);
  }
  if (f.colors) {
    gl.glEnableClientState(GL_COLOR_ARRAY);
    gl.glColorPointer(3, GL_FLOAT, 0, f.colors);
  } else {
    gl.glColor4f(1, 1, 1, 1);
  }
  {
    std::optional<Texture> texture;
    if (f.fill == Fill::kLitTextured) {
      if (f.texture->width > c.max_texture || f.texture->height > c.max_texture)
        fail(detail::concat("the ", f.texture->width, " x ", f.texture->height, " texture exceeds OpenGL's ",
                            c.max_texture, " texels per side"));
      texture.emplace(gl, *f.texture);
    }
    gl.glUniform1i(c.u_fill, static_cast<GLint>(f.fill));
    gl.glUniform4f(c.u_colour, f.surface.r, f.surface.g, f.surface.b, 1.0f);
    // The fill is pushed back a little so the edges drawn at their true depth win.
    if (f.n_edges > 0 && f.depth_test) {
      gl.glEnable(GL_POLYGON_OFFSET_FILL);
      gl.glPolygonOffset(1.0f, 1.0f);
    }
    draw_elements(gl, GL_TRIANGLES, 3, f.triangles, f.n_triangles);
    gl.glDisable(GL_POLYGON_OFFSET_FILL);
    check_gl(gl, "drawing the triangles");
  }
  gl.glDisableClientState(GL_NORMAL_ARRAY);
  gl.glDisableClientState(GL_TEXTURE_COORD_ARRAY);
  gl.glDisableClientState(GL_COLOR_ARRAY);
  gl.glColor4f(1, 1, 1, 1);  // the edges are the wire colour, untinted
  if (f.n_edges > 0) {
    gl.glUniform1i(c.u_fill, 0);
    gl.glUniform4f(c.u_colour, f.wire.r, f.wire.g, f.wire.b, 1.0f);
    gl.glLineWidth(std::min(f.line_width, c.max_line_width));
    gl.glDepthMask(GL_FALSE);
    draw_elements(gl, GL_LINES, 2, f.edges, f.n_edges);
    gl.glDepthMask(GL_TRUE);
    check_gl(gl, "drawing the edges");
  }
  gl.glDisableClientState(GL_VERTEX_ARRAY);
  gl.glUseProgram(0);
  gl.glFinish();
  check_gl(gl, "finishing the frame");
}

}  // namespace

std::vector<std::uint8_t> rasterize(const DrawList& frame) {
  Context& c = the_context();
  const std::lock_guard lock(c.mutex);
  HoldFloatingPointExceptions hold;
  if (!c.osmesa) {
    const Gl gl = load_functions();
    c.osmesa = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    if (!c.osmesa) fail("OSMesaCreateContextExt failed: cannot create an offscreen OpenGL context");
    c.gl = gl;
  }
  std::vector<std::uint8_t> pixels(4 * static_cast<std::size_t>(frame.width) * static_cast<std::size_t>(frame.height));
  const MakeCurrent current(c.osmesa, pixels, frame.width, frame.height);
  // Flags left by an earlier failed call must not be blamed on this one.
  for (int k = 0; k < 16 && c.gl.glGetError() != GL_NO_ERROR; ++k) {
  }
  if (c.program == 0) build_program(c);
  if (frame.width > c.max_viewport[0] || frame.height > c.max_viewport[1])
    fail(detail::concat("a ", frame.width, " x ", frame.height, " render exceeds OpenGL's largest viewport, ",
                        c.max_viewport[0], " x ", c.max_viewport[1]));
  draw(c, frame);
  return pixels;
}

}  // namespace adm::render::internal
