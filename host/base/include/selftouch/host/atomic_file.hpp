// Atomic file writes: data goes to "<path>.tmp-<pid>", is flushed and fsync'ed, then renamed over
// <path>. A crash or an exception at any point leaves either the old file or the complete new one,
// never a half-written file. Used by every recorder and every CSV/report writer.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace selftouch::host {

class AtomicFile {
 public:
  /// Opens the temporary file; throws SystemError naming the path on failure.
  explicit AtomicFile(std::string path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  /// Without commit(), the temporary file is removed and <path> is left untouched.
  ~AtomicFile();

  void write(std::string_view data);
  void write(const void* data, std::size_t size);
  /// Flushes, fsyncs and renames into place; throws SystemError on failure (the old file stays).
  void commit();

  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::size_t bytesWritten() const { return bytes_; }

 private:
  std::string path_;
  std::string tmp_path_;
  std::FILE* file_ = nullptr;
  std::size_t bytes_ = 0;
};

/// Writes a whole file atomically.
void writeFileAtomically(const std::string& path, std::string_view data);

}  // namespace selftouch::host
