# The generators of the example data under examples/models/ (committed; re-run to refresh):
#   cmake --build --preset release --target make_bumps_model
#   build/release/bin/make_bumps_model examples/models/bumps.json
add_executable(make_bumps_model make_bumps_model.cpp)
target_link_libraries(make_bumps_model PRIVATE adm::io)
adm_target_defaults(make_bumps_model)
