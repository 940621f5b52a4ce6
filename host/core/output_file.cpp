// The output discipline (core/output_file.h).
#include "core/output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace qc {

namespace {

Status fail(const std::string& path, const std::string& what) {
  return Status::error(StatusCode::kIoError, path + ": " + what);
}

std::string errno_text() { return std::strerror(errno); }

std::string folder_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// The mode a new file gets: 0666 less the umask, read from /proc because
// umask() cannot be read without changing it (and so racing other threads).
mode_t new_file_mode() {
  mode_t mask = 022;
  if (FILE* f = std::fopen("/proc/self/status", "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, f)) {
      unsigned m;
      if (std::sscanf(line, "Umask: %o", &m) == 1) {
        mask = mode_t(m);
        break;
      }
    }
    std::fclose(f);
  }
  return 0666 & ~mask;
}

// The temporaries open in this process, in fixed storage that a signal
// handler may read: a slot is claimed with a compare-and-swap, its path
// written, then published; unpublished before it is freed.
constexpr int kSlots = 64;
constexpr size_t kPathBytes = 4096;
struct Slot {
  std::atomic<int> state{0};  // 0 free, 1 being written, 2 published
  char path[kPathBytes];
};
Slot g_slots[kSlots];

int register_temporary(const std::string& tmp) {
  if (tmp.size() >= kPathBytes) return -1;
  for (int i = 0; i < kSlots; ++i) {
    int expected = 0;
    if (g_slots[i].state.compare_exchange_strong(expected, 1)) {
      std::memcpy(g_slots[i].path, tmp.c_str(), tmp.size() + 1);
      g_slots[i].state.store(2);
      return i;
    }
  }
  return -1;  // more than kSlots at once: still removed on failure, not on a signal
}

void unregister_temporary(int slot) {
  if (slot >= 0) g_slots[slot].state.store(0);
}

}  // namespace

Status check_output_path(const std::string& path) {
  if (path.empty()) return Status::error(StatusCode::kInvalidArgument, "an output path is empty");
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
      if (::access(path.c_str(), W_OK) != 0) return fail(path, "cannot write: " + errno_text());
      return Status::success();
    }
    if (S_ISDIR(st.st_mode)) return fail(path, "is a directory");
    if (!S_ISREG(st.st_mode))
      return fail(path, "is not a regular file, a device or a FIFO: not replaced");
  }
  const std::string folder = folder_of(path);
  if (::stat(folder.c_str(), &st) != 0)
    return fail(path, "its folder " + folder + " does not exist");
  if (!S_ISDIR(st.st_mode)) return fail(path, folder + " is not a folder");
  if (::access(folder.c_str(), W_OK | X_OK) != 0)
    return fail(path, "cannot create a file in " + folder + ": " + errno_text());
  return Status::success();
}

bool same_file(const std::string& a, const std::string& b) {
  struct stat sa, sb;
  if (::stat(a.c_str(), &sa) != 0 || ::stat(b.c_str(), &sb) != 0) return false;
  return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

Status OutputFile::open(const std::string& path) {
  discard();
  path_ = path;
  error_ = Status::success();
  if (Status s = check_output_path(path); !s.ok()) return error_ = s;
  struct stat st;
  mode_t mode = 0;
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode)) {
      // A device or a FIFO: written into; there is nothing to rename over.
      fd_ = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
      if (fd_ < 0) return error_ = fail(path, "cannot open: " + errno_text());
      direct_ = true;
      return Status::success();
    }
    mode = st.st_mode & 07777;
  } else {
    mode = new_file_mode();
  }
  // mkstemp's O_EXCL: the name is new, so nothing planted there is followed.
  std::string tmpl = path + ".tmp-XXXXXX";
  fd_ = ::mkostemp(tmpl.data(), O_CLOEXEC);
  if (fd_ < 0)
    return error_ = fail(path, "cannot create a temporary file beside it: " + errno_text());
  tmp_ = tmpl;
  slot_ = register_temporary(tmp_);
  if (::fchmod(fd_, mode) != 0) {
    error_ = fail(path, "cannot set the temporary file's mode: " + errno_text());
    discard();
    return error_;
  }
  return Status::success();
}

Status OutputFile::write(const void* data, size_t n) {
  if (!error_.ok()) return error_;
  if (fd_ < 0) return error_ = fail(path_, "not open for writing");
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      error_ = fail(path_, "write failed: " + errno_text());
      discard();
      return error_;
    }
    p += w;
    n -= size_t(w);
  }
  return Status::success();
}

// No fsync: the rename replaces a file only with a complete one in this
// process's view, and the filesystems quadcell meets (ext4's auto_da_alloc,
// tmpfs) order a rename-over after the data; forcing every output to disk
// would cost a large output seconds on a slow disk.
Status OutputFile::finish() {
  if (!error_.ok()) return error_;
  if (finished_) return Status::success();
  if (fd_ < 0) return error_ = fail(path_, "not open for writing");
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) {
    error_ = fail(path_, "write failed: " + errno_text());
    discard();
    return error_;
  }
  finished_ = true;
  return Status::success();
}

Status OutputFile::commit() {
  if (Status s = finish(); !s.ok()) return s;
  finished_ = false;
  if (direct_) {
    direct_ = false;
    return Status::success();
  }
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    error_ = fail(path_, "cannot rename the temporary file into place: " + errno_text());
    discard();
    return error_;
  }
  unregister_temporary(slot_);
  slot_ = -1;
  tmp_.clear();
  return Status::success();
}

void OutputFile::discard() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  direct_ = false;
  finished_ = false;
  if (!tmp_.empty()) ::unlink(tmp_.c_str());
  tmp_.clear();
  unregister_temporary(slot_);
  slot_ = -1;
}

Status write_file(const std::string& path, std::string_view bytes) {
  OutputFile f;
  if (Status s = f.open(path); !s.ok()) return s;
  if (Status s = f.write(bytes); !s.ok()) return s;
  return f.commit();
}

void remove_output_temporaries() {
  for (Slot& s : g_slots)
    if (s.state.load() == 2) ::unlink(s.path);
}

}  // namespace qc
