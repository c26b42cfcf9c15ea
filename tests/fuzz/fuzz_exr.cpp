// The OpenEXR grid-field reader (io::read_grid_field_exr), as load_model calls it.
#include "adm/io/field_io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = adm::fuzz::write_input("input.exr", adm::fuzz::as_view(data, size));
  adm::fuzz::expect_documented_errors([&] {
    adm::io::GridFieldInfo info;
    const auto field = adm::io::read_grid_field_exr(path, &info);
    (void)field->eval({0.5, 0.5});
  });
  return 0;
}
