#pragma once
#include <stdexcept>
#include <string>

namespace sinew {

// Base of every error the core raises; the Python layer maps it to sinew.SinewError.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A file that cannot be read or written as asked; the message names the file.
class FileError : public Error {
 public:
  FileError(const std::string& path, const std::string& problem)
      : Error(path + ": " + problem), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace sinew
