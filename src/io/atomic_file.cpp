#include "adm/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ostream>
#include <streambuf>
#include <string>
#include <string_view>
#include <system_error>

#include "adm/core/error.h"

namespace adm::io {

namespace {

// ---- the fault-injection hook (atomic_file.h) ----

enum class Fault { kNone, kWrite, kFsync };

struct FaultPlan {
  Fault fault = Fault::kNone;
  unsigned skip = 0;  // atomic writes that succeed before the faulty one
};

FaultPlan fault_plan() {
  FaultPlan plan;
  const char* env = std::getenv("ADM_TEST_WRITE_FAULT");
  if (env == nullptr) return plan;
  const std::string_view spec(env);
  const std::string_view kind = spec.substr(0, spec.find(':'));
  if (kind == "write") plan.fault = Fault::kWrite;
  else if (kind == "fsync") plan.fault = Fault::kFsync;
  if (const std::size_t colon = spec.find(':'); colon != std::string_view::npos)
    plan.skip = static_cast<unsigned>(std::strtoul(std::string(spec.substr(colon + 1)).c_str(), nullptr, 10));
  return plan;
}

/// The fault this atomic write is to suffer (kNone but for the one the hook names).
Fault fault_for_this_write() {
  static const FaultPlan plan = fault_plan();
  static std::atomic<unsigned> writes{0};
  if (plan.fault == Fault::kNone) return Fault::kNone;
  return writes++ == plan.skip ? plan.fault : Fault::kNone;
}

/// A stream buffer over a file descriptor (write(2)), keeping the first error's errno, so a
/// failure is reported with what the system said (ENOSPC, EIO, ...).
class FdBuffer final : public std::streambuf {
 public:
  FdBuffer(int fd, bool fail_writes) : fd_(fd), fail_writes_(fail_writes) { setp(buf_.data(), buf_.data() + buf_.size()); }
  [[nodiscard]] int error() const noexcept { return error_; }

 protected:
  int_type overflow(int_type ch) override {
    if (sync() != 0) return traits_type::eof();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  // Seeks (OpenEXR's writer goes back to fill in its offset table): flush, then lseek(2).
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
    if (!(which & std::ios_base::out) || sync() != 0) return pos_type(off_type(-1));
    const int whence = dir == std::ios_base::beg ? SEEK_SET : dir == std::ios_base::cur ? SEEK_CUR : SEEK_END;
    const off_t at = ::lseek(fd_, static_cast<off_t>(off), whence);
    if (at < 0) {
      error_ = errno;
      return pos_type(off_type(-1));
    }
    return pos_type(static_cast<off_type>(at));
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
    return seekoff(off_type(pos), std::ios_base::beg, which);
  }
  int sync() override {
    if (error_ != 0) return -1;
    const char* p = pbase();
    auto n = static_cast<std::size_t>(pptr() - pbase());
    while (n > 0) {
      const ssize_t k = fail_writes_ ? (errno = ENOSPC, -1) : ::write(fd_, p, n);
      if (k < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        return -1;
      }
      p += k;
      n -= static_cast<std::size_t>(k);
    }
    setp(buf_.data(), buf_.data() + buf_.size());
    return 0;
  }

 private:
  int fd_;
  bool fail_writes_;
  int error_ = 0;
  std::array<char, 1 << 16> buf_{};
};

std::string os_error(int err) { return std::system_category().message(err); }

// fsync of `dir`, the directory holding `path`: a rename into it on disk.
void sync_directory(const std::filesystem::path& dir, const std::filesystem::path& path) {
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd < 0) throw IOError("cannot sync the directory of '" + path.string() + "': " + os_error(errno));
  const int synced = ::fsync(dir_fd);
  const int err = errno;
  ::close(dir_fd);
  if (synced != 0) throw IOError("cannot sync the directory of '" + path.string() + "': " + os_error(err));
}

}  // namespace

void write_atomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write) {
  const std::filesystem::path tmp = temporary_path(path);  // checks the directory
  const std::filesystem::path dir = tmp.parent_path();
  const Fault fault = fault_for_this_write();
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) throw IOError("cannot create '" + tmp.string() + "': " + os_error(errno));
  try {
    {
      FdBuffer buffer(fd, fault == Fault::kWrite);
      std::ostream out(&buffer);
      try {
        write(out);
      } catch (const IOError&) {
        // A writer's own message for a failed stream ("disk full?"): the system's error is known.
        if (buffer.error() != 0) throw IOError("cannot write '" + path.string() + "': " + os_error(buffer.error()));
        throw;
      }
      out.flush();
      if (buffer.error() != 0) throw IOError("cannot write '" + path.string() + "': " + os_error(buffer.error()));
      if (!out) throw IOError("writing '" + path.string() + "' failed");
    }
    // The data on disk before the name: after a crash the name gives the old file or the
    // complete new one, never an empty or partial one (ext4, XFS, btrfs alike).
    if (fault == Fault::kFsync || ::fsync(fd) != 0) {
      const int err = fault == Fault::kFsync ? EIO : errno;
      throw IOError("cannot write '" + path.string() + "': fsync failed: " + os_error(err));
    }
    const int closed = ::close(fd);
    fd = -1;
    if (closed != 0) throw IOError("cannot write '" + path.string() + "': " + os_error(errno));
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw IOError("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  } catch (...) {
    if (fd >= 0) ::close(fd);
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  // The rename itself on disk: the directory's entry. The new file is in place whatever
  // happens here; a failure means only that a crash now could still show the old one.
  sync_directory(dir, path);
}

std::filesystem::path temporary_path(const std::filesystem::path& path) {
  static std::atomic<unsigned> counter{0};
  std::filesystem::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  if (!std::filesystem::is_directory(dir))
    throw IOError("cannot write '" + path.string() + "': directory '" + dir.string() + "' does not exist");
  if (std::filesystem::is_directory(path))
    throw IOError("cannot write '" + path.string() + "': it is a directory");
  // Built with += : GCC 12 reports a false -Wrestrict for "literal" + std::string at -O3.
  std::string name(".");
  name += path.filename().string();
  name += ".tmp-";
  name += std::to_string(::getpid());
  name += '-';
  name += std::to_string(counter++);
  return dir / name;
}

void commit_temporary(const std::filesystem::path& tmp, const std::filesystem::path& path) {
  std::filesystem::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  try {
    const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw IOError("cannot write '" + path.string() + "': " + os_error(errno));
    const int synced = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    if (synced != 0) throw IOError("cannot write '" + path.string() + "': fsync failed: " + os_error(err));
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw IOError("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  sync_directory(dir, path);
}

}  // namespace adm::io
