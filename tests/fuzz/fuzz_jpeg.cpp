// The JPEG decoder (render::read_jpeg), through read_image as `adm fit` and `adm detect` call it.
#include "adm/render/image.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = adm::fuzz::write_input("input.jpg", adm::fuzz::as_view(data, size));
  adm::fuzz::expect_documented_errors([&] {
    const adm::render::Image image = adm::render::read_image(path);
    adm::render::validate(image);
  });
  return 0;
}
