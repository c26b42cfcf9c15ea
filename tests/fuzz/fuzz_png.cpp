// The PNG decoder (render::read_png): textures, photos for `adm fit` / POST /api/fit, and the
// 16-bit PNG views of grid fields (io::write_grid_field_png16's files; adm has no reader of
// its own for those: they are for looking at, and read_png reads them as images).
#include "adm/render/image.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = adm::fuzz::write_input("input.png", adm::fuzz::as_view(data, size));
  adm::fuzz::expect_documented_errors([&] {
    const adm::render::Image image = adm::render::read_png(path);
    adm::render::validate(image);
  });
  return 0;
}
