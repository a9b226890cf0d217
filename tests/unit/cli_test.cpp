// The `hardline render` command as a user runs it: options, stats JSON, exit codes.
#include <array>
#include <cstdio>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "image/encode.h"
#include "test_support.h"

namespace hardline {
namespace {

struct CliRun {
  int code;
  std::string output;  // stdout and stderr
};

CliRun run_cli(const std::string& args) {
  const std::string cmd = std::string(HARDLINE_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  CliRun r{-1, {}};
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(Cli, RenderWritesImageAndStats) {
  test::ScratchDir dir("cli");
  const std::string png = dir.file("f.png"), stats = dir.file("s.json");
  const CliRun r = run_cli("render --scene builtin:default --width 80 --height 60 --orbit 20,15,2.5 --ao-samples 2 "
                        "--threads 2 --out " + png + " --stats " + stats);
  ASSERT_EQ(r.code, 0) << r.output;
  const ImageRGB8 img = read_image_rgb8(png);
  EXPECT_EQ(img.width, 80);
  EXPECT_EQ(img.height, 60);
  std::ifstream f(stats);
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_EQ(j["width"], 80);
  EXPECT_EQ(j["height"], 60);
  EXPECT_EQ(j["mode"], "full");
  EXPECT_GT(j["triangles"].get<int>(), 0);
  EXPECT_EQ(j["rays"]["primary"].get<int>(), 80 * 60);
  EXPECT_GT(j["rays"]["total"].get<int>(), j["rays"]["primary"].get<int>());
  for (const char* key : {"load", "bvh", "trace", "display", "encode", "frame"})
    EXPECT_TRUE(j["time_ms"].contains(key)) << key;
  EXPECT_TRUE(j.contains("mrays_per_s"));
}

TEST(Cli, JpegAndExrOutputs) {
  test::ScratchDir dir("cli");
  ASSERT_EQ(run_cli("render --width 32 --height 24 --shading fast --quiet --out " + dir.file("a.jpg")).code, 0);
  EXPECT_EQ(read_image_rgb8(dir.file("a.jpg")).width, 32);
  ASSERT_EQ(run_cli("render --width 32 --height 24 --shading fast --quiet --out " + dir.file("a.exr")).code, 0);
  EXPECT_EQ(read_exr(dir.file("a.exr")).height, 24);
}

TEST(Cli, BadInputGivesAClearErrorAndNonZeroExit) {
  test::ScratchDir dir("cli");
  const std::string out = " --out " + dir.file("x.png");
  CliRun r = run_cli("render --scene /nonexistent/bunny.ply" + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, testing::HasSubstr("/nonexistent/bunny.ply"));
  r = run_cli("render --camera 0,0,nan,0,0,0,0,1,0,40" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, testing::HasSubstr("not a finite number"));
  r = run_cli("render --camera 0,0,5,0,0,5,0,1,0,40" + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, testing::HasSubstr("same point"));
  r = run_cli("render --width 0" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, testing::HasSubstr("--width"));
  r = run_cli("render --frobnicate 3" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.output, testing::HasSubstr("unknown option --frobnicate"));
  r = run_cli("render --out " + dir.file("x.bmp"));
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.output, testing::HasSubstr("x.bmp"));
  r = run_cli("render --shading glossy" + out);
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.output, testing::HasSubstr("scivis"));
}

TEST(Cli, HelpListsTheOptions) {
  const CliRun r = run_cli("render --help");
  EXPECT_EQ(r.code, 0);
  for (const char* opt : {"--scene", "--orbit", "--camera", "--out", "--threads", "--shading", "--ao-samples",
                          "--bounces", "--stats"})
    EXPECT_THAT(r.output, testing::HasSubstr(opt));
}

}  // namespace
}  // namespace hardline
