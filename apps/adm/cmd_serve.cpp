// adm serve [MODEL.json] [--host H] [--port P] [--web-root DIR] [--max-faces N] [--max-level L]
//   [--texture PNG] [--base MESH]
//   the interactive browser viewer (docs/viewer.md): an HTTP server adapting the model on
//   request and serving the page. Without MODEL, the example model bumps.json.
#include <pthread.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <thread>

#include "adm/io/model_io.h"
#include "commands.h"
#include "server.h"

namespace adm::cli {

namespace {

struct ServeCmd {
  std::string model, host = "127.0.0.1", web_root, texture, base;
  int port = 8080;
  std::size_t max_faces = 250'000;
  int max_level = 24;
};

/// The share directory next to the executable: <prefix>/bin/adm -> <prefix>/share/adm (the
/// build tree has the same layout).
std::filesystem::path share_dir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  return exe.parent_path().parent_path() / "share" / "adm";
}

std::filesystem::path default_model() {
  const std::filesystem::path shared = share_dir() / "models" / "bumps.json";
  std::error_code ec;
  if (std::filesystem::is_regular_file(shared, ec)) return shared;
  return std::filesystem::path(ADM_SOURCE_DIR) / "examples" / "models" / "bumps.json";
}

std::filesystem::path default_web_root() {
  const std::filesystem::path shared = share_dir() / "web";
  std::error_code ec;
  if (std::filesystem::is_directory(shared, ec)) return shared;
  throw InvalidInput(detail::concat("adm serve: no web root at ", shared.string(),
                                    " (build the adm target, or give --web-root DIR)"));
}

int run_serve(const ServeCmd& o) {
  const std::filesystem::path model_path = o.model.empty() ? default_model() : std::filesystem::path(o.model);
  serve::Variant v;
  v.name = model_path.stem().string();
  try {
    v.model = std::make_shared<const Model>(io::load_model(model_path));
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
  v.base = o.base.empty() ? unit_square_base() : load_mesh(o.base);
  v.texture = o.texture;
  std::vector<serve::Variant> variants;
  variants.push_back(std::move(v));
  serve::ViewerLimits limits;
  limits.max_faces = o.max_faces;
  limits.max_level = o.max_level;
  serve::Viewer viewer(std::move(variants), limits);

  serve::ServeOptions options;
  options.host = o.host;
  options.port = o.port;
  options.web_root = o.web_root.empty() ? default_web_root() : std::filesystem::path(o.web_root);
  serve::HttpServer server(viewer, options);

  // SIGINT and SIGTERM are taken by one thread with sigwait, never by a handler, so stopping
  // the server runs as ordinary code. Blocked before the server starts its worker threads,
  // which inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  const int port = server.bind();
  const bool v6 = o.host.find(':') != std::string::npos;
  std::printf("adm serve: listening on http://%s%s%s:%d/\n", v6 ? "[" : "", o.host.c_str(), v6 ? "]" : "", port);
  std::fflush(stdout);
  std::cerr << "adm serve: " << model_path.string() << " (" << viewer.variants()[0].model->parameters().size()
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
      "Adapts the model on request (POST /api/adapt) and serves the page (docs/viewer.md).\n"
      "Without MODEL: <prefix>/share/adm/models/bumps.json (the build tree has the same layout),\n"
      "else examples/models/bumps.json in the source tree. The first line printed is\n"
      "'adm serve: listening on http://HOST:PORT/'. SIGINT or SIGTERM stop it cleanly.\nExamples:\n"
      "  adm serve\n"
      "  adm serve examples/models/bumps.json --port 0 --max-faces 100000");
  sub->add_option("MODEL", o->model, "A model (.json); default: the example bumps.json");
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
  sub->add_option("--base", o->base, "The base polyhedron, a mesh with (u,v) (default: the unit square)");
  return [o] { return run_serve(*o); };
}

}  // namespace adm::cli
