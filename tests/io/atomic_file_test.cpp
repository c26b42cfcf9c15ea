#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <ostream>

#include "adm/io/atomic_file.h"
#include "adm/io/mesh_io.h"
#include "io/io_test_util.h"
#include "support/shapes.h"

namespace adm {
namespace {

std::size_t files_in(const std::filesystem::path& dir) {
  return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(dir), {}));
}

TEST(AtomicWrite, AFailedWriteLeavesTheOldFileAndNoTemporary) {
  test::TempDir dir;
  test::write_text(dir / "good.obj", "old contents");
  EXPECT_THROW(io::write_atomically(dir / "good.obj",
                                    [](std::ostream& out) {
                                      out << "partial";
                                      throw IOError("simulated failure");
                                    }),
               IOError);
  EXPECT_EQ(test::read_text(dir / "good.obj"), "old contents");
  EXPECT_EQ(files_in(dir.path()), 1u);
}

TEST(AtomicWrite, AWriteTheSystemRefusesNamesThePathAndTheErrorAndLeavesTheOldFile) {
  // A real write(2) failure: the file-size limit (EFBIG) half-way through a large mesh.
  test::TempDir dir;
  test::write_text(dir / "big.ply", "old contents");
  const Mesh big = test::grid(60, 60);
  try {
    const test::FileSizeLimit limit(4096);
    io::WriteOptions ascii;
    ascii.ply_encoding = io::PlyEncoding::kAscii;
    io::write_mesh(big, dir / "big.ply", ascii);
    ADD_FAILURE() << "the write did not fail";
  } catch (const IOError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find((dir / "big.ply").string()), std::string::npos) << what;
    EXPECT_NE(what.find(std::strerror(EFBIG)), std::string::npos) << what;
  }
  EXPECT_EQ(test::read_text(dir / "big.ply"), "old contents");
  EXPECT_EQ(files_in(dir.path()), 1u);
}

TEST(AtomicWrite, ReplacesTheFileWhenComplete) {
  test::TempDir dir;
  test::write_text(dir / "m.ply", "old");
  io::write_mesh(test::grid(2, 2), dir / "m.ply");
  EXPECT_EQ(io::read_mesh(dir / "m.ply").n_faces(), 8u);
  EXPECT_EQ(files_in(dir.path()), 1u);
}

TEST(AtomicWrite, MissingDirectoryOrUnknownFormatIsAnError) {
  test::TempDir dir;
  EXPECT_THROW(io::write_mesh(test::grid(1, 1), dir / "no/such/dir/m.obj"), IOError);
  EXPECT_THROW(io::write_mesh(test::grid(1, 1), dir / "m.stl"), InvalidInput);
  EXPECT_THROW(io::write_mesh(test::grid(1, 1), dir.path()), InvalidInput);
}

}  // namespace
}  // namespace adm
