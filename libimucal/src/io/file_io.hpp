#pragma once
// Whole-file read/write and a buffered append-only file, for the file formats.

#include <filesystem>
#include <string>
#include <string_view>

#include <imucal/error.hpp>

namespace imucal::detail {

// The file's bytes; Errc::io_error naming the file and errno otherwise.
Result<std::string> read_whole_file(const std::filesystem::path& path);

// Creates or truncates `path` and writes `text`; Errc::io_error on failure (a
// short write, ENOSPC, close() failing).
Result<void> write_whole_file(const std::filesystem::path& path, std::string_view text);

// An open file descriptor written with write(2), retrying EINTR and short writes.
class OutFile {
 public:
  OutFile() = default;
  ~OutFile();  // closes, ignoring errors
  OutFile(OutFile&& other) noexcept;
  OutFile& operator=(OutFile&& other) noexcept;
  OutFile(const OutFile&) = delete;
  OutFile& operator=(const OutFile&) = delete;

  Result<void> open(const std::filesystem::path& path);  // O_CREAT | O_TRUNC, 0644
  Result<void> write(std::string_view bytes);
  Result<void> sync();  // fdatasync
  Result<void> close();
  bool is_open() const noexcept { return fd_ >= 0; }
  const std::string& name() const noexcept { return name_; }

 private:
  int fd_ = -1;
  std::string name_;
};

}  // namespace imucal::detail
