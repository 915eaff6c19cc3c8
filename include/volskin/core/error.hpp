#pragma once
// The three error tiers of volskin.
//  1. Programming errors (broken preconditions inside the library): assert.
//  2. Bad input (files, options, meshes): exceptions deriving from volskin::Error, whose
//     message names the file and what is wrong, on one line.
//  3. Numerical outcomes (gamma all zero, no convergence): a Status in the result and the report.
#include <filesystem>
#include <stdexcept>
#include <string>

/// Everything of the volskin library.
namespace volskin {

/// Exit codes of the command-line tool (docs/cli.md lists them; a bake or batch stopped by SIGINT or
/// SIGTERM exits 128 + the signal: 130, 143).
enum ExitCode : int {
  exit_ok = 0,             ///< done (`check`: clean)
  exit_problems = 1,       ///< `check` found problems; `batch` had failed files
  exit_bad_input = 2,      ///< unusable input file or invalid option
  exit_output_error = 3,   ///< an output could not be written
  exit_internal_error = 4, ///< a bug in volskin
};

/// Base of every exception volskin throws for bad input or failed I/O.
class Error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
  /// The exit code the command-line tool ends with for this error (bad input unless overridden).
  virtual ExitCode exit_code() const noexcept { return exit_bad_input; }
};

/// An input file is unusable: "FILE: ELEMENT: PROBLEM".
class InputError : public Error {
public:
  /// The message is "FILE: PROBLEM"; `problem` names the element and what is wrong with it.
  InputError(const std::filesystem::path& file, const std::string& problem)
      : Error(file.string() + ": " + problem), file_(file) {}
  /// The unusable file.
  const std::filesystem::path& file() const noexcept { return file_; }
private:
  std::filesystem::path file_;
};

/// An option or argument is invalid.
class OptionError : public Error {
public:
  using Error::Error;
};

/// An output could not be written: "FILE: PROBLEM".
class OutputError : public Error {
public:
  /// The message is "FILE: PROBLEM".
  OutputError(const std::filesystem::path& file, const std::string& problem)
      : Error(file.string() + ": " + problem) {}
  /// exit_output_error.
  ExitCode exit_code() const noexcept override { return exit_output_error; }
};

} // namespace volskin
