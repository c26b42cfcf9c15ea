// The model JSON loader (io::load_model) with its referenced files. The input is the model
// file; when it contains the line "--adm-fuzz-file--", what follows that line is written as
// "g.exr" beside the model (a grid file the model may name) and what precedes it is the
// model. The directory also holds "grid.exr", a valid 4 x 4 grid field written at start-up,
// so models naming it reach the nodes past their fields.
#include <string>
#include <vector>

#include "adm/field/grid_field.h"
#include "adm/io/field_io.h"
#include "adm/io/model_io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::vector<adm::Vec3> samples;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) samples.emplace_back(j / 3.0, i / 3.0, 0.1 * (i + j));
  const adm::GridField grid(4, 4, std::move(samples));
  adm::io::write_grid_field_exr(grid, adm::fuzz::scratch_dir() / "grid.exr");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string kSeparator = "\n--adm-fuzz-file--\n";
  const std::string_view input = adm::fuzz::as_view(data, size);
  const std::size_t cut = input.find(kSeparator);
  std::filesystem::path path;
  if (cut == std::string_view::npos) {
    path = adm::fuzz::write_input("model.json", input);
  } else {
    path = adm::fuzz::write_input("model.json", input.substr(0, cut));
    (void)adm::fuzz::write_input("g.exr", input.substr(cut + kSeparator.size()));
  }
  adm::fuzz::expect_documented_errors([&] {
    const adm::Model model = adm::io::load_model(path);
    const std::vector<double> q = model.defaults();
    (void)model.eval(q, {0.5, 0.5});
  });
  return 0;
}
