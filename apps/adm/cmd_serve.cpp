// adm serve [MODEL.json] [--host H] [--port P] [--web-root DIR] [--max-faces N] [--max-level L]
//   [--texture PNG] [--base MESH] [--person NAME.json ...]
//   the interactive browser viewer (docs/viewer.md): an HTTP server adapting the model on
//   request and serving the page. Without MODEL, the face (adm::face): the canonical face,
//   the astronaut, Hopper and the PCA face as variants, over the face's RBMT base mesh, each
//   with its landmarks (adm::vision) for POST /api/fit and its openings (the eyes closed and
//   the mouth's cavity in every mesh sent), and the face data's photos; --person adds a person
//   `adm fit --new-person` made as one more face variant (fitted, tracked, retargeted to).
#include <malloc.h>
#include <pthread.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <thread>
#include <vector>

#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adm/face/face_surface.h"
#include "adm/io/model_io.h"
#include "adm/vision/fit.h"
#include "commands.h"
#include "server.h"

namespace adm::cli {

namespace {

struct ServeCmd {
  std::string model, host = "127.0.0.1", web_root, texture, base, allow_origin;
  std::vector<std::string> allow_hosts, persons;
  int port = 8080;
  std::size_t max_faces = 250'000;
  int max_level = 24;
  double request_timeout = 10;
  std::size_t max_connections = 32;
};

/// The share directory next to the executable: <prefix>/bin/adm -> <prefix>/share/adm (the
/// build tree has the same layout).
std::filesystem::path share_dir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  return exe.parent_path().parent_path() / "share" / "adm";
}

}  // namespace

std::filesystem::path face_data_dir() {
  if (const char* env = std::getenv("ADM_FACE_DATA"); env && *env) return env;
  const std::filesystem::path shared = share_dir() / "face";
  std::error_code ec;
  if (std::filesystem::is_regular_file(shared / "canonical_face_468.obj", ec)) return shared;
  return face::default_data_directory();
}

namespace {

/// A model file adm serve shows; a file it cannot read is bad input (exit 2) like a bad one.
std::shared_ptr<const Model> load_served_model(const std::filesystem::path& path) {
  try {
    return std::make_shared<const Model>(io::load_model(path));
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
}

/// The bundled face: every person and the PCA face, the same muscles, one base mesh; each
/// with its MediaPipe landmarks for POST /api/fit, sampled once here.
std::vector<serve::Variant> face_variants(const std::vector<std::string>& persons) {
  const face::FaceData data = face::load_face_data(face_data_dir());
  const face::FaceModels models = face::build_face_models(data);
  const Mesh base = face::face_base_mesh(data).rbmt;
  const auto openings = std::make_shared<const face::FaceOpenings>(face::face_openings(data));
  std::vector<serve::Variant> out;
  for (const face::FaceVariant& f : models.variants) {
    serve::Variant v;
    v.name = f.name;
    v.model = f.model;
    v.base = base;
    v.texture = f.texture;
    auto fit = std::make_shared<serve::FitTarget>();
    fit->landmarks = std::make_shared<const vision::LandmarkModel>(f.model, data);
    fit->triangles = data.open_triangles;
    v.fit = std::move(fit);
    v.openings = openings;  // the eyes closed, the mouth's cavity
    out.push_back(std::move(v));
  }
  // Hopper first: the page opens on a real, textured, neutral face.
  std::stable_partition(out.begin(), out.end(), [](const serve::Variant& v) { return v.name == "hopper"; });
  // People made by `adm fit --new-person`: NAME.json (the face's muscles over their rest face,
  // in the face's (u,v)), over the face's base, with NAME.png beside it as the texture.
  for (const std::string& file : persons) {
    const std::filesystem::path path = file;
    serve::Variant v;
    v.name = path.stem().string();
    v.model = load_served_model(path);
    // A face: it has the face's muscles (the parameters every bundled person has), which the
    // tracked expression retargets to.
    for (const Parameter& muscle : models.variant("hopper").model->parameters()) {
      const auto& ps = v.model->parameters();
      if (std::none_of(ps.begin(), ps.end(), [&](const Parameter& p) { return p.name == muscle.name; }))
        throw InvalidInput(detail::concat("--person ", file, " is not a face model: it has no parameter '",
                                          muscle.name, "' (a person adm fit --new-person made has the face's muscles)"));
    }
    v.base = base;
    std::filesystem::path texture = path;
    texture.replace_extension(".png");
    std::error_code ec;
    if (std::filesystem::is_regular_file(texture, ec)) v.texture = texture;
    auto fit = std::make_shared<serve::FitTarget>();
    try {
      fit->landmarks = std::make_shared<const vision::LandmarkModel>(v.model, data);
    } catch (const InvalidInput& e) {
      throw InvalidInput(detail::concat("--person ", file, " is not a face model (", e.what(), ")"));
    }
    fit->triangles = data.open_triangles;
    v.fit = std::move(fit);
    v.openings = openings;
    out.push_back(std::move(v));
  }
  return out;
}

std::filesystem::path default_web_root() {
  const std::filesystem::path shared = share_dir() / "web";
  std::error_code ec;
  if (std::filesystem::is_directory(shared, ec)) return shared;
  throw InvalidInput(detail::concat("no web root at ", shared.string(),
                                    " (build the adm target, or give --web-root DIR)"));
}

int run_serve(const ServeCmd& o) {
  // SIGINT and SIGTERM are taken by one thread with sigwait, never by a handler, so stopping
  // the server runs as ordinary code. Blocked first, before any thread exists (OpenMP's, while
  // the face is built; the server's workers), since threads inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  // A client that goes away while its answer is being written must not kill the server:
  // writes to its socket fail with EPIPE instead.
  std::signal(SIGPIPE, SIG_IGN);
  // Memory that follows the load, not its history: glibc raises its mmap threshold after each
  // large free, so the meshes' buffers (a megabyte and more) would come from per-thread heaps
  // and stay there, fragmented; fixed, they are mapped and unmapped. Fewer arenas for the
  // server's threads likewise (docs/reliability.md, the load test's RSS).
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
  mallopt(M_ARENA_MAX, 4);
  std::vector<serve::Variant> variants;
  std::string what;
  if (o.model.empty()) {
    if (!o.base.empty() || !o.texture.empty())
      throw InvalidInput("--base and --texture go with a MODEL (the face has its own)");
    variants = face_variants(o.persons);
    what = "the face (" + std::to_string(variants.size()) + " variants)";
  } else {
    if (!o.persons.empty())
      throw InvalidInput("--person adds a person to the bundled face: give it without a MODEL");
    const std::filesystem::path model_path = o.model;
    serve::Variant v;
    v.name = model_path.stem().string();
    v.model = load_served_model(model_path);
    v.base = model_base(*v.model, v.model->defaults(), o.model, o.base);
    v.texture = o.texture;
    variants.push_back(std::move(v));
    what = model_path.string();
  }
  serve::ViewerLimits limits;
  limits.max_faces = o.max_faces;
  limits.max_level = o.max_level;
  serve::Viewer viewer(std::move(variants), limits);

  serve::ServeOptions options;
  options.host = o.host;
  options.port = o.port;
  options.web_root = o.web_root.empty() ? default_web_root() : std::filesystem::path(o.web_root);
  if (o.model.empty()) options.photos_dir = face_data_dir() / "photos";  // the portraits, for the fit panel
  options.allowed_hosts = o.allow_hosts;
  options.allow_origin = o.allow_origin;
  options.request_timeout_seconds = o.request_timeout;
  options.max_connections = o.max_connections;
  serve::HttpServer server(viewer, options);

  const int port = server.bind();
  const bool v6 = o.host.find(':') != std::string::npos;
  std::printf("adm serve: listening on http://%s%s%s:%d/\n", v6 ? "[" : "", o.host.c_str(), v6 ? "]" : "", port);
  std::fflush(stdout);
  std::cerr << "adm serve: " << what << " (" << viewer.variants()[0].model->parameters().size()
            << " parameters), web root " << options.web_root.string() << "; Ctrl-C stops\n";

  std::atomic<bool> done{false};
  std::atomic<int> received{0};
  std::thread waiter([&] {
    const timespec tick{0, 100'000'000};
    while (!done.load()) {
      const int sig = sigtimedwait(&signals, nullptr, &tick);
      if (sig == SIGINT || sig == SIGTERM) {
        received = sig;
        server.stop();
        return;
      }
    }
  });
  const bool ok = server.listen();
  done = true;
  waiter.join();
  if (received.load() != 0) {
    std::cerr << "adm serve: stopped (" << (received.load() == SIGINT ? "SIGINT" : "SIGTERM") << ")\n";
    return kSuccess;
  }
  if (!ok) {
    std::cerr << "adm serve: error: the server stopped unexpectedly\n";
    return kRuntimeFailure;
  }
  return kSuccess;
}

}  // namespace

Command add_serve(CLI::App& app) {
  auto o = std::make_shared<ServeCmd>();
  CLI::App* sub = app.add_subcommand("serve", "Serve the interactive browser viewer of a deformable model");
  sub->footer(
      "Adapts the model on request (POST /api/adapt), fits the face to a photo's landmarks\n"
      "(POST /api/fit) and serves the page (docs/viewer.md). MODEL is adapted over --base, else the\n"
      "base polyhedron its file names (\"base\"), else the unit square as 4 x 4 cells.\n"
      "Without MODEL: the bundled face (docs/face.md), its variants canonical, astronaut, hopper and\n"
      "pca over the face's RBMT base, data from $ADM_FACE_DATA, <prefix>/share/adm/face or the\n"
      "source tree's data/face/. The first line printed is\n"
      "'adm serve: listening on http://HOST:PORT/'. SIGINT or SIGTERM stop it cleanly.\nExamples:\n"
      "  adm serve\n"
      "  adm serve --person ada/ada.json          (after adm fit photo.jpg --new-person ada --out ada)\n"
      "  adm serve examples/models/bumps.json --port 0 --max-faces 100000");
  sub->add_option("MODEL", o->model, "A model (.json); default: the bundled face");
  sub->add_option("--host", o->host, "Address to bind (loopback by default)")->default_str("127.0.0.1");
  sub->add_option("--port", o->port, "TCP port (0: any free port)")->check(CLI::Range(0, 65535))->default_val(8080);
  sub->add_option("--web-root", o->web_root, "The viewer's static files (default: <prefix>/share/adm/web)");
  sub->add_option("--max-faces", o->max_faces, "The most faces a request may ask for (and the default)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{10'000'000}))
      ->default_val(250'000);
  sub->add_option("--max-level", o->max_level, "The deepest level a request may ask for (and the default)")
      ->check(CLI::Range(0, int(kMaxLevel)))
      ->default_val(24);
  sub->add_option("--texture", o->texture, "A PNG texture over (u,v) for the model");
  sub->add_option("--person", o->persons,
                  "A person `adm fit --new-person` made (NAME.json, with NAME.png beside it as its texture), "
                  "added to the face's variants; repeatable");
  sub->add_option("--allow-host", o->allow_hosts,
                  "A host name requests may give in their Host header besides the bound address and localhost "
                  "(repeatable); any other Host gets 403, against DNS rebinding");
  sub->add_option("--allow-origin", o->allow_origin,
                  "The one origin (e.g. http://localhost:3000) allowed cross-origin requests (CORS); default none");
  sub->add_option("--request-timeout", o->request_timeout,
                  "Seconds a connection may take to send one request; slower ones are cut off")
      ->check(CLI::Range(0.1, 3600.0))
      ->default_val(10);
  sub->add_option("--max-connections", o->max_connections, "Connections served at once; newer ones beyond are closed")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1024}))
      ->default_val(32);
  sub->add_option("--base", o->base,
                  "The base polyhedron, a mesh with (u,v) (default: the model's own, else the unit square)");
  return [o] { return run_serve(*o); };
}

}  // namespace adm::cli
