// The glTF reader (io::read_gltf), .glb and .gltf (told apart by content).
#include "adm/io/gltf.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = adm::fuzz::write_input("input.gltf", adm::fuzz::as_view(data, size));
  adm::fuzz::expect_documented_errors([&] {
    const adm::io::GltfMesh mesh = adm::io::read_gltf(path);
    adm::io::validate(mesh);
  });
  return 0;
}
