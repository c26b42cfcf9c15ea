// adm serve's API without a socket (serve::Api::handle, which every HTTP route of
// serve::HttpServer goes through): the Host, Origin and Content-Type screening, the routing,
// the query of POST /api/fit, the JSON bodies of POST /api/adapt and /api/fit, the static
// paths. The model is examples/models/bumps.json over the unit square as 4 x 4 cells; caps of
// 2,000 faces and level 8 bound the work of any request. It is not a face, so POST /api/fit
// answers 409 once its query is parsed, and POST /api/track once its body is (its landmarks
// included); the landmarks are vision::parse_landmarks, which fuzz_landmarks covers too.
//
// Input: a request in HTTP's shape: "METHOD TARGET" on the first line, then "Name: value"
// lines, an empty line, and the body (the rest). TARGET's query is split on '&' and '='.
#include <array>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "fuzz_util.h"
#include "server.h"

namespace {

std::unique_ptr<adm::serve::Viewer> viewer;
std::unique_ptr<adm::serve::Api> api;

std::string_view next_line(std::string_view& rest) {
  const std::size_t end = rest.find('\n');
  std::string_view line = rest.substr(0, end);
  rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  adm::serve::Variant v;
  v.name = "bumps";
  v.model = std::make_shared<const adm::Model>(
      adm::io::load_model(std::filesystem::path(ADM_EXAMPLES_DIR) / "models" / "bumps.json"));
  v.base = adm::unit_square_mesh(4);
  std::vector<adm::serve::Variant> variants;
  variants.push_back(std::move(v));
  adm::serve::ViewerLimits limits;
  limits.max_faces = 2000;
  limits.max_level = 8;
  limits.max_states = 4;
  viewer = std::make_unique<adm::serve::Viewer>(std::move(variants), limits);
  adm::serve::ServeOptions options;
  // A small web root of its own: index.html, sub/page.js, and a file beside it not to serve.
  const std::filesystem::path root = adm::fuzz::scratch_dir() / "web";
  std::filesystem::create_directories(root / "sub");
  (void)adm::fuzz::write_input("web/index.html", "<title>root</title>");
  (void)adm::fuzz::write_input("web/sub/page.js", "export {};");
  (void)adm::fuzz::write_input("secret.txt", "SECRET");
  options.web_root = root;
  options.allow_origin = "http://localhost:3000";
  api = std::make_unique<adm::serve::Api>(*viewer, options);
  api->set_port(8080);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view rest = adm::fuzz::as_view(data, size);
  adm::serve::ApiRequest request;
  const std::string_view first = next_line(rest);
  const std::size_t space = first.find(' ');
  request.method = std::string(first.substr(0, space));
  std::string_view target = space == std::string_view::npos ? std::string_view("/") : first.substr(space + 1);
  const std::size_t q = target.find('?');
  request.path = std::string(target.substr(0, q));
  if (q != std::string_view::npos) {
    std::string_view query = target.substr(q + 1);
    while (!query.empty()) {
      const std::size_t amp = query.find('&');
      const std::string_view pair = query.substr(0, amp);
      const std::size_t eq = pair.find('=');
      request.query.emplace(std::string(pair.substr(0, eq)),
                            eq == std::string_view::npos ? std::string() : std::string(pair.substr(eq + 1)));
      query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    }
  }
  while (!rest.empty()) {
    const std::string_view line = next_line(rest);
    if (line.empty()) break;
    const std::size_t colon = line.find(':');
    const std::string name = std::string(line.substr(0, colon));
    std::string_view value = colon == std::string_view::npos ? std::string_view() : line.substr(colon + 1);
    while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
    if (name == "Host") request.host = value;
    else if (name == "Origin") request.origin = value;
    else if (name == "Content-Type") request.content_type = value;
  }
  request.body = std::string(rest);
  // handle() never throws for a request: every refusal is a response.
  const adm::serve::ApiResponse response = api->handle(request);
  if (response.status < 200 || response.status > 599) std::abort();
  return 0;
}
