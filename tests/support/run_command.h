// Runs a command line as a user would (through the shell), capturing stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace adm::test {

struct CommandResult {
  int code = -1;    ///< the exit code, or -1 if the command did not exit normally
  std::string out;  ///< stdout and stderr together
};

/// `prefix` goes before the command (environment assignments such as "ADM_PROGRESS=1 ").
inline CommandResult run_command(const std::string& command, const std::string& prefix = "") {
  const std::string cmd = prefix + command + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  CommandResult r;
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace adm::test
