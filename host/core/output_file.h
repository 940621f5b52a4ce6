// One way of writing a file, for every file quadcell writes (meshes, glTF,
// stats, JSON, pictures, caches): whole or not at all, never through a
// predictable name, never replacing what is not a regular file. The free
// functions (write_file, check_output_path, same_file,
// remove_output_temporaries) are in the public header.
//
// A regular (or absent) destination is written to a temporary created with
// O_EXCL beside it (so a planted symlink cannot redirect the write), given the
// mode a new file would get (0666 less the umask) or that of the file it
// replaces, and renamed over the destination only when every write has
// succeeded. A destination that exists and is a character device or a FIFO
// (/dev/null, a pipe to another program) is written into directly; any other
// kind (a directory, a socket, a block device) is refused. On failure only the
// temporary is removed: a file that was there before stays as it was.
#pragma once

#include <quadcell/quadcell.h>

#include <cstddef>
#include <string>
#include <string_view>

namespace qc {

class OutputFile {
 public:
  OutputFile() = default;
  ~OutputFile() { discard(); }
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  // Opens the temporary for `path` (or `path` itself where it is a device or
  // a FIFO). Errors name `path`.
  Status open(const std::string& path);
  // Writes all n bytes (the caller buffers); the first failure is kept and
  // returned by every later call and by commit.
  Status write(const void* data, size_t n);
  Status write(std::string_view text) { return write(text.data(), text.size()); }
  // Closes the file, checking the close: every byte is written, but the
  // temporary is not yet in place (several files then commit together).
  Status finish();
  // Finishes (if not done) and renames the temporary into place. After a
  // failure nothing is left but what was there before.
  Status commit();
  // Drops the temporary (if not committed).
  void discard();

  const std::string& path() const { return path_; }

 private:
  std::string path_, tmp_;
  int fd_ = -1;
  bool direct_ = false;    // a device or FIFO, written in place
  bool finished_ = false;  // closed by finish(), not yet renamed
  int slot_ = -1;          // in the registry of temporaries (remove_output_temporaries)
  Status error_;
};

}  // namespace qc
