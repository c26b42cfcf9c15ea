#include "adm/vision/detector.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "adm/core/check.h"
#include "adm/core/error.h"

extern char** environ;

namespace adm::vision {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kMaxSide = 8192;
constexpr std::size_t kStderrTail = 4096;  // bytes of the worker's stderr kept for messages
constexpr const char* kSetupHint = "run scripts/setup, then rebuild (the build copies the detector to share/adm/detector)";

std::string errno_text(int e) { return std::strerror(e); }

/// A file descriptor closed on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = o.release();
    }
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  [[nodiscard]] int get() const noexcept { return fd_; }
  [[nodiscard]] bool valid() const noexcept { return fd_ >= 0; }
  int release() noexcept { return std::exchange(fd_, -1); }
  void reset() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

bool is_file(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_regular_file(p, ec);
}

/// The files a detector directory must hold.
const std::vector<std::string>& required_files() {
  static const std::vector<std::string> files{"detect.mjs", "facemesh.js", "models/blazeface.json",
                                              "models/blazeface.bin", "models/facemesh.json", "models/facemesh.bin"};
  return files;
}

std::string missing_in(const std::filesystem::path& dir) {
  std::string missing;
  for (const std::string& f : required_files())
    if (!is_file(dir / f)) missing += (missing.empty() ? "" : ", ") + f;
  return missing;
}

/// DetectorOptions::directory's search: the option, $ADM_DETECTOR_DIR, share/adm/detector
/// beside the executable, the build tree's.
std::filesystem::path find_directory(const DetectorOptions& options) {
  if (!options.directory.empty()) {
    if (const std::string m = missing_in(options.directory); !m.empty())
      throw IOError(detail::concat("the landmark detector's directory '", options.directory.string(), "' lacks ", m,
                                   ": ", kSetupHint));
    return options.directory;
  }
  if (const char* env = std::getenv("ADM_DETECTOR_DIR"); env && *env) {
    if (const std::string m = missing_in(env); !m.empty())
      throw IOError(detail::concat("$ADM_DETECTOR_DIR ('", env, "') lacks ", m, ": ", kSetupHint));
    return env;
  }
  std::vector<std::filesystem::path> tried;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path().parent_path() / "share" / "adm" / "detector");
#ifdef ADM_DETECTOR_BUILD_DIR
  tried.emplace_back(ADM_DETECTOR_BUILD_DIR);
#endif
  for (const auto& dir : tried)
    if (missing_in(dir).empty()) return dir;
  std::string where;
  for (const auto& dir : tried) where += (where.empty() ? "" : ", ") + dir.string();
  throw IOError(detail::concat("the landmark detector's files (detect.mjs, its models and TensorFlow.js) are in none of ",
                               where.empty() ? std::string("(no candidate)") : where, ": ", kSetupHint,
                               "; or set ADM_DETECTOR_DIR"));
}

std::string find_node(const DetectorOptions& options) {
  if (!options.node.empty()) return options.node;
  if (const char* env = std::getenv("ADM_NODE"); env && *env) return env;
  return "node";
}

void set_nonblocking(int fd) {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0)
    throw IOError("landmark detector: fcntl(O_NONBLOCK) failed: " + errno_text(errno));
}

const char* json_type(const nlohmann::json& j) { return j.type_name(); }

}  // namespace

struct Detector::Impl {
  DetectorOptions options;
  std::filesystem::path directory;
  std::string node;
  pid_t pid = -1;
  Fd input;    // the worker's stdin (our end of a socket pair: send() with MSG_NOSIGNAL)
  Fd output;   // the worker's stdout
  Fd errors;   // the worker's stderr
  std::string out_buffer;  // stdout bytes not yet consumed (up to a line)
  std::string err_tail;    // the last kStderrTail bytes of stderr
  double load_seconds = 0;

  ~Impl() { stop(); }

  [[nodiscard]] bool running() const noexcept { return pid > 0; }

  std::string stderr_excerpt() const {
    std::string t = err_tail;
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.empty()) return "";
    return "; its stderr ends: " + t;
  }

  void start() {
    directory = find_directory(options);
    node = find_node(options);
    // stdin: a socket pair, so a write to a worker that died fails with EPIPE instead of raising
    // SIGPIPE in this process (MSG_NOSIGNAL); stdout and stderr: pipes. All close-on-exec, so
    // no other child started meanwhile inherits them; dup2 in the worker clears the flag.
    int sv[2], out_pipe[2], err_pipe[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
      throw IOError("landmark detector: socketpair failed: " + errno_text(errno));
    Fd in_parent(sv[0]), in_child(sv[1]);
    if (::pipe2(out_pipe, O_CLOEXEC) != 0) throw IOError("landmark detector: pipe failed: " + errno_text(errno));
    Fd out_parent(out_pipe[0]), out_child(out_pipe[1]);
    if (::pipe2(err_pipe, O_CLOEXEC) != 0) throw IOError("landmark detector: pipe failed: " + errno_text(errno));
    Fd err_parent(err_pipe[0]), err_child(err_pipe[1]);
    // Only our direction of the socket is used.
    ::shutdown(in_parent.get(), SHUT_RD);

    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, in_child.get(), STDIN_FILENO);
    posix_spawn_file_actions_adddup2(&actions, out_child.get(), STDOUT_FILENO);
    posix_spawn_file_actions_adddup2(&actions, err_child.get(), STDERR_FILENO);
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 34))
    // Descriptors the parent opened without close-on-exec do not leak into the worker.
    posix_spawn_file_actions_addclosefrom_np(&actions, 3);
#endif
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    // The worker starts with default signal dispositions and an empty mask whatever this
    // process blocks or ignores (SIGPIPE included).
    sigset_t all, none;
    sigfillset(&all);
    sigemptyset(&none);
    posix_spawnattr_setsigdefault(&attr, &all);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);

    const std::string script = (directory / "detect.mjs").string();
    // V8 without background threads (--single-threaded): its garbage collector's and
    // compilers' worker threads otherwise run after each frame's reply, beside the caller's fit
    // and re-adaptation, and on a 2-core machine preempt them (BENCHMARKS.md, "Tracking a
    // video": frames whose fit + filter + adapt take over 5 ms, 24-27 -> 0-3 of 436 in a run;
    // the detection itself 40 -> 31 ms a frame).
    std::vector<std::string> args{node, "--single-threaded", script};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const auto t0 = Clock::now();
    pid_t child = -1;
    const int rc = ::posix_spawnp(&child, node.c_str(), &actions, &attr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) {
      if (rc == ENOENT)
        throw IOError(detail::concat("Node.js ('", node, "') was not found",
                                     node.find('/') == std::string::npos ? " on the PATH" : "",
                                     ": the landmark detector needs it; run scripts/setup (or set ADM_NODE)"));
      throw IOError(detail::concat("cannot start Node.js ('", node, "') for the landmark detector: ", errno_text(rc)));
    }
    pid = child;
    in_child.reset();
    out_child.reset();
    err_child.reset();
    input = std::move(in_parent);
    output = std::move(out_parent);
    errors = std::move(err_parent);
    set_nonblocking(input.get());
    set_nonblocking(output.get());
    set_nonblocking(errors.get());
    out_buffer.clear();
    err_tail.clear();

    nlohmann::json ready;
    try {
      ready = parse_reply(exchange({}, "the start"), "the start");
    } catch (...) {
      stop();
      throw;
    }
    if (ready.contains("error")) {
      const std::string message = ready["error"].is_string() ? ready["error"].get<std::string>() : ready["error"].dump();
      stop();
      throw IOError("the landmark detector failed to start: " + message);
    }
    if (const auto it = ready.find("ready"); it == ready.end() || !it->is_boolean() || !it->get<bool>()) {
      stop();
      throw IOError("the landmark detector sent an unexpected first line: " + ready.dump().substr(0, 200));
    }
    load_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }

  /// Waits up to `grace` for the worker to exit, then kills it; always reaps it. Returns how it
  /// ended ("" if there was none).
  std::string reap(std::chrono::milliseconds grace) noexcept {
    if (pid <= 0) return "";
    int status = 0;
    pid_t r = 0;
    const auto deadline = Clock::now() + grace;
    for (;;) {
      r = ::waitpid(pid, &status, WNOHANG);
      if (r == pid || (r < 0 && errno != EINTR)) break;
      if (Clock::now() >= deadline) {
        r = 0;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    std::string how;
    if (r == 0) {
      ::kill(pid, SIGKILL);
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      how = "killed";
    } else if (r == pid && WIFEXITED(status)) {
      how = detail::concat("it exited with status ", WEXITSTATUS(status));
    } else if (r == pid && WIFSIGNALED(status)) {
      how = detail::concat("it was killed by signal ", WTERMSIG(status));
    }
    pid = -1;
    return how;
  }

  /// Closes the worker's stdin (it exits at the end of its input), waits a moment, then kills
  /// it; always reaps it.
  void stop() noexcept {
    input.reset();
    output.reset();
    errors.reset();
    (void)reap(std::chrono::seconds(2));
  }

  /// Ends the worker after a protocol failure (giving one that is exiting a moment to finish,
  /// then killing it), reaps it and throws IOError: what went wrong, how the worker ended, the
  /// detail (e.g. the offending line), the end of its stderr.
  [[noreturn]] void fail(const std::string& what, const std::string& detail_text = "") {
    input.reset();
    drain_stderr(200);
    const std::string how = reap(std::chrono::milliseconds(500));
    const std::string tail = stderr_excerpt();
    output.reset();
    errors.reset();
    throw IOError(detail::concat("the landmark detector (", node, " ", (directory / "detect.mjs").string(), ") ", what,
                                 how.empty() ? "" : " (" + how + ")", detail_text.empty() ? "" : ": " + detail_text,
                                 tail));
  }

  void read_stderr() {
    char buf[4096];
    for (;;) {
      const ssize_t n = ::read(errors.get(), buf, sizeof buf);
      if (n > 0) {
        err_tail.append(buf, static_cast<std::size_t>(n));
        if (err_tail.size() > kStderrTail) err_tail.erase(0, err_tail.size() - kStderrTail);
        continue;
      }
      if (n == 0) errors.reset();
      else if (errno == EINTR) continue;
      else if (errno != EAGAIN && errno != EWOULDBLOCK) errors.reset();
      return;
    }
  }

  void drain_stderr(int milliseconds) {
    const auto deadline = Clock::now() + std::chrono::milliseconds(milliseconds);
    while (errors.valid()) {
      pollfd p{errors.get(), POLLIN, 0};
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return;
      const int r = ::poll(&p, 1, static_cast<int>(left));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return;
      read_stderr();
    }
  }

  /// Sends `request` (may be empty), then returns the next line of the worker's stdout,
  /// reading its stderr meanwhile. Fails (killing the worker) on EOF, a write error or the
  /// timeout.
  std::string exchange(std::span<const std::span<const std::uint8_t>> request, const std::string& what) {
    std::size_t part = 0, offset = 0;
    const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(options.timeout_seconds));
    for (;;) {
      while (part < request.size() && offset == request[part].size()) ++part, offset = 0;
      const bool sending = part < request.size();
      if (const std::size_t nl = out_buffer.find('\n'); nl != std::string::npos) {
        std::string line = out_buffer.substr(0, nl);
        out_buffer.erase(0, nl + 1);
        // An answer before the whole frame was read means the worker gave up on the stream.
        if (sending) fail("answered before reading all of " + what, line.substr(0, 200));
        return line;
      }
      pollfd fds[3];
      nfds_t n = 0;
      const int out_slot = static_cast<int>(n);
      fds[n++] = {output.get(), POLLIN, 0};
      int err_slot = -1, in_slot = -1;
      if (errors.valid()) err_slot = static_cast<int>(n), fds[n++] = {errors.get(), POLLIN, 0};
      if (sending) in_slot = static_cast<int>(n), fds[n++] = {input.get(), POLLOUT, 0};
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) fail(detail::concat("gave no answer for ", what, " within ", options.timeout_seconds, " s"));
      const int r = ::poll(fds, n, static_cast<int>(std::min<long long>(left, 1000)));
      if (r < 0) {
        if (errno == EINTR) continue;
        fail("could not be polled: " + errno_text(errno));
      }
      if (err_slot >= 0 && fds[err_slot].revents != 0) read_stderr();
      if (in_slot >= 0 && (fds[in_slot].revents & (POLLOUT | POLLERR | POLLHUP)) != 0) {
        const std::span<const std::uint8_t> chunk = request[part].subspan(offset);
        const ssize_t w = ::send(input.get(), chunk.data(), std::min<std::size_t>(chunk.size(), 1 << 20), MSG_NOSIGNAL);
        if (w > 0) offset += static_cast<std::size_t>(w);
        else if (w < 0 && errno != EINTR && errno != EAGAIN && errno != EWOULDBLOCK)
          fail(detail::concat("stopped reading its input during ", what, " (", errno_text(errno), ")"));
      }
      if (fds[out_slot].revents != 0) {
        char buf[65536];
        const ssize_t got = ::read(output.get(), buf, sizeof buf);
        if (got > 0) out_buffer.append(buf, static_cast<std::size_t>(got));
        else if (got == 0) fail(detail::concat("ended during ", what));
        else if (errno != EINTR && errno != EAGAIN && errno != EWOULDBLOCK)
          fail(detail::concat("could not be read during ", what, " (", errno_text(errno), ")"));
      }
    }
  }

  nlohmann::json parse_reply(const std::string& line, const std::string& what) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object())
      fail("sent a line that is not a JSON object during " + what, line.substr(0, 200));
    return j;
  }
};

Detector::Detector(const DetectorOptions& options) : impl_(std::make_unique<Impl>()) {
  ADM_CHECK(options.refinements >= 0 && options.refinements <= 16, "detector: refinements ", options.refinements,
            " is not in 0 .. 16");
  ADM_CHECK(std::isfinite(options.timeout_seconds) && options.timeout_seconds > 0,
            "detector: timeout_seconds must be positive, not ", options.timeout_seconds);
  impl_->options = options;
  impl_->start();
}

Detector::~Detector() = default;

double Detector::load_seconds() const noexcept { return impl_->load_seconds; }

Detection Detector::detect(const RgbaView& image, const std::string& image_name, const DetectRequest& request) {
  ADM_CHECK(image.width >= 1 && image.width <= kMaxSide && image.height >= 1 && image.height <= kMaxSide, image_name,
            ": size ", image.width, " x ", image.height, " is not in 1 .. ", kMaxSide, " per side");
  const std::size_t bytes = 4 * static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height);
  ADM_CHECK(image.rgba.size() == bytes, image_name, ": ", image.rgba.size(), " bytes, but a ", image.width, " x ",
            image.height, " RGBA image has ", bytes);
  ADM_CHECK(request.refinements >= -1 && request.refinements <= 16, image_name, ": refinements ",
            request.refinements, " is not in 0 .. 16 (or -1: the detector's)");
  Impl& d = *impl_;
  nlohmann::json head{{"width", image.width},
                      {"height", image.height},
                      {"refinements", request.refinements >= 0 ? request.refinements : d.options.refinements}};
  if (const Landmarks* p = request.previous) {
    ADM_CHECK(p->scheme == kMediaPipeScheme && p->points.size() == kMediaPipeLandmarks &&
                  p->units == LandmarkUnits::kPixels,
              image_name, ": the previous landmarks must be ", kMediaPipeLandmarks, " ", kMediaPipeScheme,
              " points in pixels");
    nlohmann::json pts = nlohmann::json::array();
    for (std::size_t i = 0; i < p->points.size(); ++i) {
      const Landmark& l = p->points[i];
      ADM_CHECK(l.present && l.position.head<2>().allFinite(), image_name, ": previous landmark ", i,
                " is missing or not finite");
      pts.push_back({l.position.x(), l.position.y()});
    }
    head["previous"] = std::move(pts);
  }
  if (!d.running()) d.start();  // restarted after a failure

  std::string header = head.dump();
  header.push_back('\n');
  const std::span<const std::uint8_t> parts[] = {
      {reinterpret_cast<const std::uint8_t*>(header.data()), header.size()}, image.rgba};
  const std::string what = "the image " + image_name;
  const nlohmann::json j = d.parse_reply(d.exchange(parts, what), what);
  if (j.contains("error")) {
    // The worker answered and goes on: the frame is lost, not the process.
    const std::string message = j["error"].is_string() ? j["error"].get<std::string>() : j["error"].dump();
    throw IOError(detail::concat("the landmark detector failed on ", image_name, ": ", message));
  }
  const auto number = [&](const nlohmann::json& v, const char* name) {
    if (!v.is_number()) d.fail(detail::concat("sent a ", json_type(v), " as ", name, " for ", image_name));
    return v.get<double>();
  };
  if (!j.contains("faces") || !j["faces"].is_number_integer())
    d.fail(detail::concat("sent no face count for ", image_name, ": ", j.dump().substr(0, 200)));
  Detection out;
  out.faces = j["faces"].get<int>();
  out.seconds_detect = j.contains("seconds_detect") ? number(j["seconds_detect"], "seconds_detect") : 0.0;
  out.seconds_mesh = j.contains("seconds_mesh") ? number(j["seconds_mesh"], "seconds_mesh") : 0.0;
  if (const auto it = j.find("tracked"); it != j.end() && it->is_boolean()) out.tracked = it->get<bool>();
  if (out.faces <= 0) throw InvalidInput("no face found in " + image_name);

  const nlohmann::json& pts = j["points"];
  if (!pts.is_array() || pts.size() != kMediaPipeLandmarks)
    d.fail(detail::concat("sent ", pts.is_array() ? pts.size() : 0, " points instead of ", kMediaPipeLandmarks,
                          " for ", image_name));
  Landmarks& lm = out.landmarks;
  lm.scheme = kMediaPipeScheme;
  lm.units = LandmarkUnits::kPixels;
  lm.image_width = image.width;
  lm.image_height = image.height;
  lm.detector = kDetectorName;
  lm.faces = out.faces;
  lm.points.resize(kMediaPipeLandmarks);
  for (std::size_t i = 0; i < kMediaPipeLandmarks; ++i) {
    const nlohmann::json& p = pts[i];
    if (!p.is_array() || p.size() != 3) d.fail(detail::concat("sent a malformed point ", i, " for ", image_name));
    Landmark& l = lm.points[i];
    for (int c = 0; c < 3; ++c) {
      const double v = number(p[static_cast<std::size_t>(c)], "a coordinate");
      if (!std::isfinite(v)) d.fail(detail::concat("sent a non-finite coordinate of point ", i, " for ", image_name));
      l.position[c] = v;
    }
    l.present = true;
    l.has_z = true;
  }
  if (const auto it = j.find("box"); it != j.end() && it->is_array() && it->size() == 4) {
    std::array<double, 4> box{};
    for (std::size_t c = 0; c < 4; ++c) box[c] = number((*it)[c], "the box");
    lm.box = box;
  }
  if (const auto it = j.find("score"); it != j.end() && it->is_number()) lm.score = it->get<double>();
  return out;
}

}  // namespace adm::vision
