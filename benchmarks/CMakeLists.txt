# adm-bench: adm's workloads and the same workloads on OpenMesh and CGAL (and the linear
# re-evaluation against Eigen and a STREAM triad), in one binary so they run side by side in
# the same process (release build only).
find_package(benchmark REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)  # CONFIG: CGAL puts its own FindOpenMesh module on the path
find_package(CGAL REQUIRED)

add_executable(adm-bench main.cpp alloc_counter.cpp mesh_bench.cpp adaptive_bench.cpp eval_bench.cpp
  baselines/openmesh_bench.cpp baselines/cgal_bench.cpp
  baselines/openmesh_adaptive.cpp baselines/cgal_adaptive.cpp baselines/eigen_eval.cpp adapt_bench.cpp face_bench.cpp
  fit_bench.cpp view_bench.cpp)
# Eigen's GEMV at its best on this machine (its SSE2 build is much slower at k = 50).
set_source_files_properties(baselines/eigen_eval.cpp PROPERTIES
  COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-march=native>")
target_include_directories(adm-bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adm-bench PRIVATE adm::vision adm::render adm::face adm::adapt adm::hierarchy adm::mesh adm::field benchmark::benchmark
  OpenMeshCore CGAL::CGAL OpenMP::OpenMP_CXX)
target_compile_definitions(adm-bench PRIVATE _USE_MATH_DEFINES ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm-bench)

# adm-fit-study: the fit's measured accuracy (synthetic ground truth over random cases, the
# calibration of its standard deviations, and --e2e: rendered faces through the real detector).
add_executable(adm-fit-study fit_study.cpp)
target_link_libraries(adm-fit-study PRIVATE adm::video adm::vision adm::render adm::face adm::adapt adm::hierarchy adm::mesh
  nlohmann_json::nlohmann_json)
target_compile_definitions(adm-fit-study PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm-fit-study)

# adm-view-study: the triangles the view criterion saves against the contour criterion at the
# same screen-space error (BENCHMARKS.md, view-dependent adaptation).
add_executable(adm-view-study view_study.cpp)
target_link_libraries(adm-view-study PRIVATE adm::render adm::face adm::adapt adm::hierarchy adm::mesh adm::field
  nlohmann_json::nlohmann_json)
target_compile_definitions(adm-view-study PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm-view-study)
add_test(NAME bench.view_study COMMAND adm-view-study --quick)
set_tests_properties(bench.view_study PROPERTIES LABELS bench TIMEOUT 300)

# The Detect benchmarks and adm-fit-study --e2e run the landmark detector from the build tree's
# share/adm/detector (copied by adm_share).
if(TARGET adm_share)
  add_dependencies(adm-bench adm_share)
  add_dependencies(adm-fit-study adm_share)
endif()

# Smoke test: every workload runs once and passes its own result checks (no timing asserted).
add_test(NAME bench.smoke COMMAND adm-bench --benchmark_min_time=0.001 --benchmark_repetitions=1)
set_tests_properties(bench.smoke PROPERTIES LABELS bench FAIL_REGULAR_EXPRESSION "ERROR OCCURRED|error_message")
