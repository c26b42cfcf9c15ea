#include <gtest/gtest.h>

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
