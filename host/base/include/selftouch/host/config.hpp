// Configuration files: a small, documented INI dialect (docs/config.md).
//
//   # comment            ; comment
//   [section]
//   key = value          values: numbers, true/false, strings ("quoted" or bare), lists "1, 2, 3"
//
// Keys are addressed as "section.key" (keys before any section have no prefix). Every lookup that
// fails throws ConfigError naming the file, the line of the key (when it exists) and the key, so a
// user can fix the file without reading the code. Unknown keys can be reported with
// `requireKnown()` so that a typo never silently falls back to a default.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "selftouch/host/error.hpp"

namespace selftouch::host {

class Config {
 public:
  /// Reads and parses a file; throws ConfigError (file, line) on a syntax error or I/O failure.
  static Config load(const std::string& path);
  /// Parses text; `origin` names it in errors (e.g. "<scenario paper>").
  static Config parse(const std::string& text, const std::string& origin);

  [[nodiscard]] bool has(const std::string& key) const;
  [[nodiscard]] const std::string& origin() const { return origin_; }

  [[nodiscard]] std::string getString(const std::string& key) const;
  [[nodiscard]] std::string getString(const std::string& key, const std::string& fallback) const;
  [[nodiscard]] double getDouble(const std::string& key) const;
  [[nodiscard]] double getDouble(const std::string& key, double fallback) const;
  /// Like getDouble, but also checks lo <= value <= hi and names the range in the error.
  [[nodiscard]] double getDouble(const std::string& key, double fallback, double lo, double hi) const;
  [[nodiscard]] long long getInt(const std::string& key) const;
  [[nodiscard]] long long getInt(const std::string& key, long long fallback) const;
  [[nodiscard]] bool getBool(const std::string& key) const;
  [[nodiscard]] bool getBool(const std::string& key, bool fallback) const;
  /// A comma-separated list of numbers; `expected_size` 0 = any length.
  [[nodiscard]] std::vector<double> getDoubles(const std::string& key, std::size_t expected_size = 0) const;
  [[nodiscard]] std::optional<std::vector<double>> findDoubles(const std::string& key,
                                                               std::size_t expected_size = 0) const;

  /// All keys, in file order ("section.key").
  [[nodiscard]] std::vector<std::string> keys() const;
  /// Throws ConfigError for the first key not in `known` (a typo must not pass silently).
  void requireKnown(const std::set<std::string>& known) const;
  /// Sets or overrides a key (command-line overrides such as --set sim.rate_hz=1000).
  void set(const std::string& key, const std::string& value);

 private:
  struct Entry {
    std::string value;
    int line = 0;
  };
  [[nodiscard]] const Entry& entry(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;

  std::string origin_;
  std::map<std::string, Entry> entries_;
  std::vector<std::string> order_;
};

}  // namespace selftouch::host
