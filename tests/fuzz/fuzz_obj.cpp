// The OBJ reader, as `adm refine`, `adm info` and the others call it (io::read_mesh).
#include "adm/io/mesh_io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = adm::fuzz::write_input("input.obj", adm::fuzz::as_view(data, size));
  adm::fuzz::expect_documented_errors([&] {
    adm::io::ReadReport report;
    const adm::Mesh mesh = adm::io::read_mesh(path, {}, &report);
    mesh.validate();
  });
  return 0;
}
