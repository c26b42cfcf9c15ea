// Progress on long operations: a bar redrawn in place on stderr when stderr is a terminal,
// nothing otherwise (logs and pipes stay clean). ADM_PROGRESS=1 forces it on, =0 off.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace adm::cli {

class ProgressBar {
 public:
  /// `total` steps of work for the operation `what`.
  ProgressBar(std::string what, int total) : what_(std::move(what)), total_(total > 0 ? total : 1) {
    const char* force = std::getenv("ADM_PROGRESS");
    shown_ = force && *force ? force[0] == '1' : ::isatty(STDERR_FILENO) == 1;
  }
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  ~ProgressBar() { finish(); }

  /// Step `done` of total reached; `label` says what is being done now.
  void update(int done, const std::string& label) {
    if (!shown_) return;
    constexpr int kWidth = 28;
    const int filled = kWidth * (done < total_ ? done : total_) / total_;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    std::fprintf(stderr, "\r\033[K%s [%s%s] %d/%d %5.1f s  %s", what_.c_str(), std::string(std::size_t(filled), '#').c_str(),
                 std::string(std::size_t(kWidth - filled), '.').c_str(), done, total_, s, label.c_str());
    std::fflush(stderr);
    open_ = true;
  }
  /// Ends the bar's line (done once; the destructor calls it).
  void finish() {
    if (open_) std::fputc('\n', stderr);
    open_ = false;
  }
  [[nodiscard]] bool shown() const noexcept { return shown_; }

 private:
  std::string what_;
  int total_;
  bool shown_ = false, open_ = false;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

}  // namespace adm::cli
