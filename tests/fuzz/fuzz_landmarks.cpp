// adm-landmarks v1 (vision::parse_landmarks): `adm fit --landmarks` and POST /api/fit's body.
#include "adm/vision/landmarks.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  adm::fuzz::expect_documented_errors([&] {
    const adm::vision::Landmarks landmarks = adm::vision::parse_landmarks(adm::fuzz::as_view(data, size), "fuzz");
    (void)landmarks.n_present();
  });
  return 0;
}
