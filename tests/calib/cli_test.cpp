// End-to-end tests of `selftouch calibrate`: the command function on synthesized files, and the
// real selftouch binary once (registration, exit codes, last-line JSON).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <variant>

#include "selftouch/calib/calibrate_command.hpp"
#include "selftouch/calib/contact_pairs.hpp"

namespace fs = std::filesystem;

namespace {

// A small strict JSON reader for the tests (objects, arrays, strings, numbers, true/false/null).
struct Json {
  using Object = std::map<std::string, Json>;
  using Array = std::vector<Json>;
  std::variant<std::nullptr_t, bool, double, std::string, Array, Object> v;
  [[nodiscard]] const Json& operator[](const std::string& k) const { return std::get<Object>(v).at(k); }
  [[nodiscard]] const Json& operator[](std::size_t i) const { return std::get<Array>(v).at(i); }
  [[nodiscard]] double num() const { return std::get<double>(v); }
  [[nodiscard]] const std::string& str() const { return std::get<std::string>(v); }
  [[nodiscard]] std::size_t size() const { return std::get<Array>(v).size(); }
  [[nodiscard]] bool has(const std::string& k) const { return std::get<Object>(v).count(k) != 0; }
};

class JsonParser {
 public:
  explicit JsonParser(std::string s) : s_(std::move(s)) {}
  Json parse() {
    Json j = value();
    ws();
    if (i_ != s_.size()) throw std::runtime_error("trailing characters in JSON");
    return j;
  }

 private:
  void ws() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  void expect(char c) {
    ws();
    if (i_ >= s_.size() || s_[i_] != c) throw std::runtime_error(std::string("JSON: expected ") + c);
    ++i_;
  }
  std::string string() {
    expect('"');
    std::string out;
    while (i_ < s_.size() && s_[i_] != '"') {
      if (s_[i_] == '\\') {
        ++i_;
        const char e = s_.at(i_);
        out += e == 'n' ? '\n' : e == 't' ? '\t' : e == 'r' ? '\r' : e;
        if (e == 'u') throw std::runtime_error("JSON: \\u not supported by the test reader");
      } else {
        out += s_[i_];
      }
      ++i_;
    }
    expect('"');
    return out;
  }
  Json value() {
    ws();
    if (i_ >= s_.size()) throw std::runtime_error("JSON: unexpected end");
    const char c = s_[i_];
    if (c == '{') {
      ++i_;
      Json::Object o;
      ws();
      if (s_.at(i_) == '}') {
        ++i_;
        return Json{o};
      }
      while (true) {
        const std::string k = string();
        expect(':');
        if (o.count(k) != 0) throw std::runtime_error("JSON: duplicate key " + k);
        o[k] = value();
        ws();
        if (s_.at(i_) == ',') {
          ++i_;
          continue;
        }
        expect('}');
        return Json{o};
      }
    }
    if (c == '[') {
      ++i_;
      Json::Array a;
      ws();
      if (s_.at(i_) == ']') {
        ++i_;
        return Json{a};
      }
      while (true) {
        a.push_back(value());
        ws();
        if (s_.at(i_) == ',') {
          ++i_;
          continue;
        }
        expect(']');
        return Json{a};
      }
    }
    if (c == '"') return Json{string()};
    for (const auto& [word, val] : {std::pair<const char*, Json>{"true", Json{true}},
                                    {"false", Json{false}},
                                    {"null", Json{nullptr}}}) {
      if (s_.compare(i_, std::strlen(word), word) == 0) {
        i_ += std::strlen(word);
        return val;
      }
    }
    std::size_t used = 0;
    const double d = std::stod(s_.substr(i_), &used);
    i_ += used;
    return Json{d};
  }
  std::string s_;
  std::size_t i_ = 0;
};

struct CmdRun {
  int code;
  std::string out;
  std::string err;
  [[nodiscard]] std::string lastLine() const {
    std::string s = out;
    while (!s.empty() && s.back() == '\n') s.pop_back();
    const auto nl = s.rfind('\n');
    return nl == std::string::npos ? s : s.substr(nl + 1);
  }
  [[nodiscard]] Json json() const { return JsonParser(lastLine()).parse(); }
};

CmdRun run(std::vector<std::string> args) {
  args.insert(args.begin(), "calibrate");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  std::ostringstream out, err;
  const int code =
      selftouch::calib::runCalibrateCommand(static_cast<int>(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

class CalibrateCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (fs::temp_directory_path() / ("selftouch_calib_cli_" + std::to_string(::getpid()))).string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  [[nodiscard]] std::string path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

}  // namespace

TEST_F(CalibrateCli, SynthesizeThenCalibrateJson) {
  const std::string csv = path("pairs.csv");
  const CmdRun s = run({"--synthesize", csv, "--pairs", "50", "--noise-mm", "0.5", "--outliers", "0.15",
                        "--seed", "1", "--json"});
  ASSERT_EQ(s.code, 0) << s.err;
  EXPECT_EQ(s.json()["n_outliers"].num(), 8);
  ASSERT_TRUE(fs::exists(csv));

  const CmdRun r = run({csv, "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = r.json();
  ASSERT_EQ(j["X_pb_fb"].size(), 4u);
  for (std::size_t row = 0; row < 4; ++row) ASSERT_EQ(j["X_pb_fb"][row].size(), 4u);
  EXPECT_EQ(j["X_pb_fb"][3][0].num(), 0.0);
  EXPECT_EQ(j["X_pb_fb"][3][3].num(), 1.0);
  EXPECT_NEAR(j["X_pb_fb"][1][3].num(), 0.90, 2e-3);  // the synthetic truth's translation y
  EXPECT_EQ(j["n_pairs"].num(), 50);
  EXPECT_EQ(j["n_outliers"].num(), 8);
  EXPECT_GT(j["rms_before_mm"].num(), 5.0);
  EXPECT_LT(j["rms_after_mm"].num(), 1.0);
  EXPECT_LT(j["heldout_rms_after_mm"].num(), 1.0);
  EXPECT_GE(j["heldout_rms_after_mm"].num(), 0.5 * j["rms_after_mm"].num());
  ASSERT_EQ(j["sigma_translation_mm"].size(), 3u);
  ASSERT_EQ(j["sigma_rotation_deg"].size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_GT(j["sigma_translation_mm"][k].num(), 0.0);
    EXPECT_LT(j["sigma_translation_mm"][k].num(), 1.0);
    EXPECT_GT(j["sigma_rotation_deg"][k].num(), 0.0);
  }
  EXPECT_EQ(j["condition"].str(), "ok");
  EXPECT_EQ(j["robust"].str(), "cauchy");
  EXPECT_LT(j["truth_translation_error_mm"].num(), 1.0);
  // The human-readable lines come first.
  EXPECT_NE(r.out.find("held-out (5-fold interleaved)"), std::string::npos) << r.out;

  // Without --json: no JSON line. --robust none: the outliers drag the fit.
  const CmdRun plain = run({csv, "--robust", "none", "--folds", "0"});
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_EQ(plain.out.find('{'), std::string::npos);
  EXPECT_NE(plain.out.find("robust loss none"), std::string::npos);
  const Json none = run({csv, "--robust=none", "--json"}).json();
  EXPECT_EQ(none["n_outliers"].num(), 0);
  EXPECT_GT(none["truth_translation_error_mm"].num(), 2.0 * j["truth_translation_error_mm"].num());

  // --nominal replaces the file's nominal transform for rms_before.
  const Json ident = run({csv, "--json", "--nominal", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"}).json();
  EXPECT_GT(ident["rms_before_mm"].num(), 500.0);  // identity is ~1 m off
  EXPECT_EQ(ident["rms_after_mm"].num(), j["rms_after_mm"].num());
}

TEST_F(CalibrateCli, DegenerateSetIsReported) {
  const std::string csv = path("line.csv");
  ASSERT_EQ(run({"--synthesize", csv, "--layout", "line", "--pairs", "30"}).code, 0);
  const CmdRun r = run({csv, "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.json()["condition"].str(), "degenerate");
  EXPECT_NE(r.json()["warning"].str().find("singular values"), std::string::npos);
  EXPECT_NE(r.err.find("warning"), std::string::npos);
  const std::string plane = path("plane.csv");
  ASSERT_EQ(run({"--synthesize", plane, "--layout", "plane", "--pairs", "30"}).code, 0);
  EXPECT_EQ(run({plane, "--json"}).json()["condition"].str(), "ok");
}

TEST_F(CalibrateCli, BadInputNamesLineAndColumnAndExitsOne) {
  const std::string csv = path("bad.csv");
  ASSERT_EQ(run({"--synthesize", csv, "--pairs", "10"}).code, 0);
  std::ifstream in(csv);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  // Break field 21 (p_pb_contact_y_m) of the third data row.
  std::vector<std::string> lines;
  std::string l;
  std::istringstream li(text);
  while (std::getline(li, l)) lines.push_back(l);
  std::size_t header = 0;
  while (lines[header].rfind("t_s,", 0) != 0) ++header;
  std::string& row = lines[header + 3];
  std::size_t pos = 0;
  for (int c = 1; c < 21; ++c) pos = row.find(',', pos) + 1;
  row.insert(pos, "x");
  std::ofstream o(csv, std::ios::trunc);
  for (const auto& x : lines) o << x << "\n";
  o.close();
  const int line_no = static_cast<int>(header) + 4;

  const CmdRun r = run({csv});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(csv + ":" + std::to_string(line_no) + ":21: column 'p_pb_contact_y_m': not a number"),
            std::string::npos)
      << r.err;
  const CmdRun j = run({csv, "--json"});
  EXPECT_EQ(j.code, 1);
  EXPECT_EQ(j.json()["line"].num(), line_no);
  EXPECT_EQ(j.json()["column"].num(), 21);
  EXPECT_EQ(j.json()["column_name"].str(), "p_pb_contact_y_m");
  EXPECT_EQ(run({path("missing.csv")}).code, 1);
}

TEST_F(CalibrateCli, UsageErrorsExitTwo) {
  const std::string csv = path("ok.csv");
  ASSERT_EQ(run({"--synthesize", csv}).code, 0);
  EXPECT_EQ(run({}).code, 2);
  EXPECT_EQ(run({csv, csv}).code, 2);
  EXPECT_EQ(run({csv, "--bogus"}).code, 2);
  EXPECT_EQ(run({csv, "--robust", "tukey"}).code, 2);
  EXPECT_EQ(run({csv, "--folds", "1"}).code, 2);
  EXPECT_EQ(run({csv, "--folds", "many"}).code, 2);
  EXPECT_EQ(run({csv, "--nominal", "1 2 3"}).code, 2);
  EXPECT_EQ(run({csv, "--pairs", "5"}).code, 2);
  EXPECT_EQ(run({"--synthesize", csv, "--outliers", "1.5"}).code, 2);
  EXPECT_EQ(run({"--synthesize", csv, "--layout", "cube"}).code, 2);
  EXPECT_EQ(run({"--synthesize", csv, "--robust", "none"}).code, 2);
  const CmdRun h = run({"--help"});
  EXPECT_EQ(h.code, 0);
  EXPECT_NE(h.out.find("usage: selftouch calibrate"), std::string::npos);
}

#ifdef SELFTOUCH_BINARY
TEST_F(CalibrateCli, TheSelftouchBinaryRunsIt) {
  const std::string csv = path("bin.csv");
  const std::string bin = SELFTOUCH_BINARY;
  auto sh = [](const std::string& cmd, std::string& out) {
    std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
    if (!p) return -1;
    std::array<char, 4096> buf{};
    std::size_t got = 0;
    while ((got = std::fread(buf.data(), 1, buf.size(), p.get())) > 0) out.append(buf.data(), got);
    const int status = pclose(p.release());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  std::string out;
  ASSERT_EQ(sh(bin + " calibrate --synthesize " + csv + " --pairs 40 --seed 3 2>&1", out), 0) << out;
  out.clear();
  ASSERT_EQ(sh(bin + " calibrate " + csv + " --json 2>/dev/null", out), 0) << out;
  CmdRun r{0, out, ""};
  const Json j = r.json();
  EXPECT_EQ(j["n_pairs"].num(), 40);
  EXPECT_TRUE(j.has("heldout_rms_after_mm"));
  out.clear();
  EXPECT_EQ(sh(bin + " calibrate --nope 2>/dev/null", out), 2);
  out.clear();
  EXPECT_NE(sh(bin + " help", out), 2);
  EXPECT_NE(out.find("calibrate"), std::string::npos);
}
#else
TEST(CalibrateCliBinary, IsConfigured) {
  FAIL() << "SELFTOUCH_BINARY is not defined: the binary test cannot run";
}
#endif
