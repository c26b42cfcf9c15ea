// Camera files (vision::parse_camera): `adm refine --strategy view --camera FILE`, an adm-camera
// document or adm fit's fit.json. A camera that parses is checked and written back, and the
// written document must read back as the same camera.
#include <cstdlib>

#include "adm/vision/camera_io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  adm::fuzz::expect_documented_errors([&] {
    const adm::ViewCamera c = adm::vision::parse_camera(adm::fuzz::as_view(data, size), "fuzz");
    const adm::ViewCamera r = adm::vision::parse_camera(adm::vision::format_camera(c), "round trip");
    if (r.rotation != c.rotation || r.translation != c.translation || r.focal != c.focal || r.cx != c.cx ||
        r.cy != c.cy || r.width != c.width || r.height != c.height || r.near != c.near)
      std::abort();  // format_camera's document does not read back as the camera
  });
  return 0;
}
