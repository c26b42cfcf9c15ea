// The logic of `adm serve` (docs/viewer.md): variants of deformable models, adapted on
// request for the browser viewer, and the HTTP server around them.
//
//   Variant        a named model with its base polyhedron, default parameters and texture
//   FitTarget      what POST /api/fit needs of a face variant: its landmarks on the model
//   Viewer         the HTTP-free part: describe() for GET /api/model, adapt() for
//                  POST /api/adapt (validation, the adaptive states, the binary mesh), fit()
//                  for POST /api/fit (landmarks in, the fitted pose and parameters out)
//   resolve_static which file under the web root a URL path names, if any
//   Api            every route, HTTP-free: a request (method, path, query, the headers that
//                  matter, body) in, a response (status, type, body, headers) out; the Host,
//                  Origin and Content-Type checks against DNS rebinding and cross-site posts
//   HttpServer     cpp-httplib around an Api: body size cap, timeouts, connection cap
//
// Concurrency: a Viewer keeps one AdaptiveModel per adaptation setting (variant, strategy,
// thresholds, max_level, max_faces; not the parameters, the camera or the budget, which each
// request re-adapts the setting's mesh to), at most ViewerLimits::max_states of them (least recently
// used dropped). Each has its own mutex, held for the whole of one request's re-adaptation and
// encoding, so requests for the same setting run one after the other on one mesh (each
// re-adapts incrementally from the mesh the previous one left) and requests for different
// settings run in parallel. The map of states has its own mutex, held only to look up, insert
// or drop an entry; an entry dropped while a request uses it lives until that request ends.
// fit() touches no state: it reads the variant's LandmarkModel (const, shared by every
// request), so fits run in parallel with each other and with adaptations. track() keeps one
// tracking session per client (a vision::Tracker), at most ViewerLimits::max_sessions, each
// with its own mutex: a session's frames are served one at a time (a frame arriving while the
// previous one is served is refused, 429, so a client cannot queue them), then its mesh comes
// from the adaptive state of its setting, as adapt()'s.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "adm/core/error.h"
#include "adm/field/model.h"
#include "adm/hierarchy/hierarchy.h"
#include "adm/mesh/mesh.h"

namespace adm {
class AdaptiveModel;
}
namespace adm::vision {
class LandmarkModel;
}
namespace adm::face {
struct FaceOpenings;
}

namespace adm::serve {

/// A face variant's landmarks, for fitting it to a photo's (POST /api/fit).
struct FitTarget {
  /// The MediaPipe-468 landmarks on the variant's model (the same Model object).
  std::shared_ptr<const vision::LandmarkModel> landmarks;
  /// Triangles over the landmarks (the canonical face mesh's, eyes and mouth open), sent with
  /// each fit so the page can draw the projected wireframe.
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// One individual the viewer can show.
struct Variant {
  std::string name;                    ///< unique, non-empty, no '/'
  std::shared_ptr<const Model> model;  ///< shared between variants that differ only in q
  Mesh base;                           ///< the base polyhedron: a triangle mesh with "v:uv"
  std::filesystem::path texture;       ///< a PNG, or empty for none
  std::vector<double> q;               ///< the variant's default parameters (empty: the model's)
  /// For POST /api/fit: the face's landmarks on this variant's model; null for a model that is
  /// not a face (the endpoint then answers 409).
  std::shared_ptr<const FitTarget> fit;
  /// A face's openings in (u,v): when set, the surface sent closes the eyes and lines the mouth
  /// with its cavity (adm/face/face_surface.h); null: the mesh as it is.
  std::shared_ptr<const face::FaceOpenings> openings;
};

struct ViewerLimits {
  std::size_t max_faces = 250'000;  ///< no request may ask for more (and the default)
  Level max_level = 24;             ///< no request may ask for more (and the default)
  std::size_t max_states = 8;       ///< adaptive states kept (see the file comment)
  std::size_t max_sessions = 8;     ///< webcam tracking sessions kept (POST /api/track)
};

/// A request the viewer refuses: an HTTP status (4xx) and a message naming the field.
class RequestError : public InvalidInput {
 public:
  RequestError(int status, std::string field, const std::string& message)
      : InvalidInput(message), status_(status), field_(std::move(field)) {}
  [[nodiscard]] int status() const noexcept { return status_; }
  [[nodiscard]] const std::string& field() const noexcept { return field_; }

 private:
  int status_;
  std::string field_;
};

/// The body of POST /api/adapt's answer (docs/viewer.md, "The mesh"): all little-endian,
///   0  char[4]  magic "ADMM"
///   4  uint32   version (2)
///   8  uint32   vertex count V
///  12  uint32   triangle count F
///  16  uint32   stats length S in bytes (the JSON padded with spaces to a multiple of 4)
///  20  char[S]  stats JSON (UTF-8)
///      float32  positions [3V], normals [3V] (unit, area-weighted), uv [2V], colours [3V]
///               (linear RGB in [0, 1], multiplying the material's colour or texture)
///      uint32   indices [3F] into the V vertices
/// The surface is face::face_surface()'s: first the mesh's live vertices in index order and
/// its faces (counter-clockwise in (u,v)), then, with `openings`, the eyes' triangles and the
/// mouth's cavity (its own vertices). The stats gain "surface_vertices" (V), "surface_faces"
/// (F), "eye_triangles" and "cavity_triangles"; their "vertices" and "faces" stay the mesh's.
inline constexpr std::uint32_t kMeshFormatVersion = 2;
inline constexpr std::size_t kMeshHeaderBytes = 20;
[[nodiscard]] std::string encode_mesh(const Mesh& mesh, nlohmann::json stats,
                                      const face::FaceOpenings* openings = nullptr);

class Viewer {
 public:
  /// \throws InvalidInput for no variants, an empty, duplicate or '/'-containing name, a
  /// missing model, a base without "v:uv", a q that is invalid for the model, a texture that
  /// is not a readable file, or limits out of range.
  Viewer(std::vector<Variant> variants, const ViewerLimits& limits = {});
  ~Viewer();
  Viewer(const Viewer&) = delete;
  Viewer& operator=(const Viewer&) = delete;

  /// GET /api/model: variants with their parameters, strategies with their thresholds, caps.
  [[nodiscard]] nlohmann::json describe() const;
  /// POST /api/adapt: parses and checks the request, re-adapts, returns the encoded mesh.
  /// Besides variant, params, strategy, thresholds, max_level and max_faces, the request may
  /// carry "pose" {rotation, translation} and "camera" {focal, cx, cy, width, height, near?}
  /// (fit.json's members and conventions, adm/adapt/view_camera.h; required by the
  /// view-dependent strategies "view" and "contour+view", whose states are re-adapted to each
  /// new camera with AdaptiveModel::set_view) and "budget" (faces; AdaptiveModel::set_budget,
  /// 0: the thresholds). Docs: docs/viewer.md, "The camera" and "The budget".
  /// \throws RequestError (400) naming the field for malformed JSON, a wrong shape, unknown
  /// names, non-finite or out-of-range values; anything else it throws is a server error.
  [[nodiscard]] std::string adapt(std::string_view body);
  /// POST /api/fit: `body` is adm-landmarks v1 (vision::parse_landmarks); `query` the URL's
  /// parameters: variant=NAME (default: the first), free=pose,camera,expression,identity
  /// (the groups estimated; default all). Returns vision::format_fit()'s JSON plus "variant",
  /// "triangles" (FitTarget::triangles), "landmarks_used" and "server_seconds".
  /// \throws RequestError: 400 naming the field (body.points[3][0], variant, free, ...) for
  /// bad landmarks or parameters, 409 for a variant that is not a face (no FitTarget).
  [[nodiscard]] std::string fit(std::string_view body, const std::multimap<std::string, std::string>& query = {}) const;
  /// POST /api/track (docs/viewer.md, "Webcam"): one frame of a client's webcam. The body is
  /// /api/adapt's (variant, params, strategy, thresholds, max_level, max_faces) plus
  ///   "session"    the client's tracking session, [A-Za-z0-9_-]{1,64} (required);
  ///   "time"       the frame's time in seconds, increasing within the session (required);
  ///   "landmarks"  adm-landmarks v1 (mediapipe-468, px), or null where the page's detector
  ///                found no face (required);
  ///   "reset"      true: start the session's tracking over (optional).
  /// The session's vision::Tracker (the tracking variant's landmarks: the first face variant
  /// with identity parameters, so anyone's face can be tracked) fits, filters and pools the
  /// identity; the filtered parameters the requested variant shares by name replace its own
  /// (retargeting: the person tracked drives the variant's expressions), and the variant's
  /// adaptive state re-adapts to them. Returns adapt()'s mesh, its stats with "track": the
  /// frame's status, the filtered parameters, the pose and the fit's residual. At most
  /// ViewerLimits::max_sessions sessions are kept (least recently used dropped).
  /// \throws RequestError: 400 naming the field as adapt() and for the fields above (a time
  /// that does not increase, bad landmarks: "landmarks.points[3][0]"), 409 when no variant can
  /// be fitted, 429 "session" while the same session's previous frame is still being served.
  [[nodiscard]] std::string track(std::string_view body);
  /// Webcam tracking sessions currently kept.
  [[nodiscard]] std::size_t n_sessions() const;
  /// Whether any variant can be fitted (POST /api/fit).
  [[nodiscard]] bool can_fit() const noexcept;
  /// The texture of a variant, or nullopt for an unknown variant or one without.
  [[nodiscard]] std::optional<std::filesystem::path> texture(std::string_view variant) const;
  /// Adaptive states currently kept.
  [[nodiscard]] std::size_t n_states() const;
  [[nodiscard]] const std::vector<Variant>& variants() const noexcept { return variants_; }
  [[nodiscard]] const ViewerLimits& limits() const noexcept { return limits_; }

 private:
  struct State;
  struct Request;
  struct Session;
  [[nodiscard]] Request parse(std::string_view body) const;
  [[nodiscard]] Request parse(const nlohmann::json& j, bool tracking) const;
  /// Re-adapts the request's state to r.q and encodes the mesh; `extra` joins the stats.
  [[nodiscard]] std::string adapt(const Request& r, nlohmann::json extra, std::chrono::steady_clock::time_point t0);
  [[nodiscard]] std::shared_ptr<Session> session_for(const std::string& id);
  [[nodiscard]] std::shared_ptr<State> state_for(const std::string& key);
  [[nodiscard]] std::size_t find_variant(const std::string& name, const std::string& field) const;

  std::vector<Variant> variants_;
  ViewerLimits limits_;
  mutable std::mutex states_mutex_;
  std::unordered_map<std::string, std::shared_ptr<State>> states_;
  std::uint64_t clock_ = 0;  // LRU stamps, under states_mutex_
  std::size_t track_variant_ = 0;  // the variant whose landmarks the tracker fits
  mutable std::mutex sessions_mutex_;
  std::unordered_map<std::string, std::shared_ptr<Session>> sessions_;
  std::uint64_t session_clock_ = 0;  // under sessions_mutex_
};

/// The file under `root` that URL path `path` (already percent-decoded, starting with '/')
/// names: "/" is "/index.html". nullopt for anything that is not a regular file inside root
/// once symlinks are resolved: "..", "." or empty segments, backslashes, NUL, a path that
/// resolves outside root (so a symlink out of it), a directory, a missing file.
[[nodiscard]] std::optional<std::filesystem::path> resolve_static(const std::filesystem::path& root,
                                                                  std::string_view path);

struct ServeOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  ///< 0: any free port
  std::filesystem::path web_root;
  std::size_t max_body_bytes = 64 * 1024;  ///< larger request bodies get 413
  /// Photos for the page's "Fit a photo" panel (GET /api/photos, /api/photos/NAME): the .png,
  /// .jpg and .jpeg files directly in this directory, listed once at start-up. Empty: none.
  std::filesystem::path photos_dir;
  /// Host names a request's Host header may give besides the bound address (and "localhost"
  /// for a loopback or wildcard address): e.g. the machine's name when bound to 0.0.0.0.
  std::vector<std::string> allowed_hosts;
  /// The one origin ("http://example.org:3000") whose cross-origin requests are allowed:
  /// it gets Access-Control-Allow-Origin and its preflights are answered. Empty: none.
  std::string allow_origin;
  /// Seconds a connection may take to send one request (its headers and body), counted from
  /// when it is accepted or its previous answer was sent; a slower one is cut off.
  double request_timeout_seconds = 10;
  /// Seconds one read or one write on a socket may wait.
  double io_timeout_seconds = 5;
  /// Connections served at once (one thread each); more wait, within request_timeout_seconds.
  std::size_t max_connections = 32;
};

/// A request as the Api sees it, whatever carried it: the method, the path (percent-decoded,
/// starting with '/'), the query's parameters, the three headers the API reads, the body.
struct ApiRequest {
  std::string method;
  std::string path;
  std::multimap<std::string, std::string> query;
  std::string host;          ///< the Host header (empty: none)
  std::string origin;        ///< the Origin header (empty: none)
  std::string content_type;  ///< the Content-Type header (empty: none)
  std::string body;
};

/// The answer: a status, a Content-Type and a body (errors: JSON {"error", "field"}), and
/// headers to add (Allow, the CORS headers).
struct ApiResponse {
  int status = 200;
  std::string content_type;
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

/// Every route of adm serve (docs/viewer.md, "The API" and "Security"), without HTTP.
/// Before routing, screen() refuses (Host and Origin are compared case-insensitively):
///   403 "host"          a Host that is not the bound address or an allowed name with the
///                       bound port (DNS rebinding), or no Host at all;
///   403 "origin"        a POST or a preflight (OPTIONS) from an Origin that is neither the
///                       server's own (http://HOST) nor ServeOptions::allow_origin;
///   415 "content-type"  a POST whose Content-Type is not application/json (both POST
///                       endpoints take JSON), so a plain HTML form cannot post.
/// Responses to ServeOptions::allow_origin carry Access-Control-Allow-Origin; no others do.
/// Thread-safe as Viewer is: handle() may run on many threads at once.
class Api {
 public:
  /// \throws InvalidInput if the web root is not a directory.
  Api(Viewer& viewer, const ServeOptions& options);
  /// The port the server is bound to, which Host must name (ServeOptions::port until set).
  void set_port(int port);
  /// The refusals above, from the request's method, path and headers alone (its body is not
  /// read yet); nullopt when the request may go on.
  [[nodiscard]] std::optional<ApiResponse> screen(const ApiRequest& request) const;
  /// screen(), then the route. Never throws for anything a client sends: a request error is
  /// its 4xx, an internal error 500.
  [[nodiscard]] ApiResponse handle(const ApiRequest& request);
  [[nodiscard]] const ServeOptions& options() const noexcept { return options_; }

 private:
  [[nodiscard]] ApiResponse route(const ApiRequest& request);
  [[nodiscard]] bool host_allowed(std::string_view host) const;
  [[nodiscard]] nlohmann::json photos_json() const;
  void add_cors(const ApiRequest& request, ApiResponse& response) const;

  Viewer& viewer_;
  ServeOptions options_;
  std::filesystem::path root_;
  std::map<std::string, std::filesystem::path> photos_;
  int port_;
};

/// The photos of a directory, as ServeOptions::photos_dir lists them: regular files named
/// [A-Za-z0-9_-][A-Za-z0-9_.-]* ending in .png, .jpg or .jpeg, sorted by name. None for a
/// missing directory.
[[nodiscard]] std::map<std::string, std::filesystem::path> list_photos(const std::filesystem::path& dir);

/// cpp-httplib serving an Api (a Viewer under /api/ and the static files of a web root).
/// Errors are JSON {"error": message, "field": name} with a 4xx or 5xx status. Bodies over
/// ServeOptions::max_body_bytes get 413, header lines over 8 KiB 400 (cpp-httplib's cap);
/// a connection slower than request_timeout_seconds to send a request is shut down;
/// max_connections threads serve connections.
class HttpServer {
 public:
  /// \throws InvalidInput if the web root is not a directory.
  HttpServer(Viewer& viewer, const ServeOptions& options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;
  /// Binds host:port. \returns the port bound. \throws IOError if it cannot.
  int bind();
  /// Serves until stop(); call after bind(). \returns false if the server failed.
  bool listen();
  /// Makes listen() return (from any thread, not from a signal handler).
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace adm::serve
