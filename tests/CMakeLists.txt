find_package(GTest REQUIRED)
include(GoogleTest)

find_package(CGAL REQUIRED)  # only support/delaunay.cpp includes it
add_library(adm_test_support STATIC support/shapes.cpp support/fpe.cpp support/delaunay.cpp)
target_include_directories(adm_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adm_test_support PUBLIC adm::mesh GTest::gtest PRIVATE CGAL::CGAL)
adm_target_defaults(adm_test_support)

add_executable(adm_tests
  mesh/build_test.cpp mesh/queries_test.cpp mesh/operators_test.cpp mesh/attributes_test.cpp
  mesh/property_test.cpp io/obj_test.cpp io/ply_test.cpp io/atomic_file_test.cpp
  hierarchy/hierarchy_test.cpp hierarchy/adaptive_test.cpp hierarchy/queue_test.cpp field/field_test.cpp field/model_test.cpp
  field/sampled_model_test.cpp field/batch_eval_test.cpp field/pca_test.cpp io/field_io_test.cpp io/model_io_test.cpp io/gltf_test.cpp io/caps_test.cpp adapt/adapt_test.cpp
  face/face_test.cpp render/render_test.cpp)
# OpenEXR, libpng, nlohmann-json: the I/O tests write malformed files and read PNGs back;
# OSMesa: the render tests check no context is left current.
target_link_libraries(adm_tests PRIVATE adm_test_support adm::io adm::adapt adm::face adm::render GTest::gtest_main
  OpenEXR::OpenEXR PNG::PNG nlohmann_json::nlohmann_json PkgConfig::OSMesa)
target_compile_definitions(adm_tests PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm_tests)
gtest_discover_tests(adm_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# adm::vision: fitting against synthetic ground truth, the landmarks format.
add_executable(adm_vision_tests vision/fit_test.cpp vision/landmarks_test.cpp vision/filter_test.cpp vision/tracker_test.cpp
  vision/camera_io_test.cpp)
target_link_libraries(adm_vision_tests PRIVATE adm::vision adm::face GTest::gtest_main)
target_compile_definitions(adm_vision_tests PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm_vision_tests)
gtest_discover_tests(adm_vision_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS vision)

# adm::video: round trips through each container, truncated and corrupt files, atomic writes
# (small frames, a few seconds in all). Named video.* so `ctest -R video` selects them.
add_executable(adm_video_tests video/video_test.cpp video/face_render_test.cpp video/appearance_test.cpp)
target_link_libraries(adm_video_tests PRIVATE adm::video adm::render adm::face GTest::gtest_main)
target_compile_definitions(adm_video_tests PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm_video_tests)
gtest_discover_tests(adm_video_tests TEST_PREFIX video. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS video TIMEOUT 120)

# The landmark detector: the Node.js worker on the shipped portraits (share/adm/detector, copied
# by the adm_share target), read_image, and adm detect end to end when the CLI is built.
add_executable(adm_vision_detect_tests vision/detector_test.cpp)
target_link_libraries(adm_vision_detect_tests PRIVATE adm::vision adm::render adm::io GTest::gtest_main
  nlohmann_json::nlohmann_json)
target_include_directories(adm_vision_detect_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(adm_vision_detect_tests PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
if(TARGET adm)
  target_sources(adm_vision_detect_tests PRIVATE cli/detect_test.cpp cli/fit_test.cpp)
  target_compile_definitions(adm_vision_detect_tests PRIVATE ADM_CLI="$<TARGET_FILE:adm>")
  add_dependencies(adm_vision_detect_tests adm)
endif()
if(TARGET adm_share)
  add_dependencies(adm_vision_detect_tests adm_share)
endif()
adm_target_defaults(adm_vision_detect_tests)
gtest_discover_tests(adm_vision_detect_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS vision TIMEOUT 120)

if(TARGET adm)
  add_executable(adm_cli_tests cli/cli_test.cpp)
  target_link_libraries(adm_cli_tests PRIVATE adm::io adm::render GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(adm_cli_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(adm_cli_tests PRIVATE ADM_CLI="$<TARGET_FILE:adm>"
                             ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data" ADM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
  adm_target_defaults(adm_cli_tests)
  add_dependencies(adm_cli_tests adm)
  gtest_discover_tests(adm_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cli)

  # adm animate: its video read back, its truth against the path's specification, bad paths.
  # Named cli.* so `ctest -R cli` selects them.
  # A test of the adm executable on rendered video: it runs ADM_CLI, which needs the face's
  # share directory.
  function(adm_video_cli_test name source)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE adm::video adm::io GTest::gtest_main nlohmann_json::nlohmann_json)
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(${name} PRIVATE ADM_CLI="$<TARGET_FILE:adm>")
    adm_target_defaults(${name})
    add_dependencies(${name} adm)
    if(TARGET adm_share)
      add_dependencies(${name} adm_share)
    endif()
  endfunction()
  adm_video_cli_test(adm_animate_tests cli/animate_test.cpp)
  gtest_discover_tests(adm_animate_tests TEST_PREFIX cli. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cli TIMEOUT 300)

  # adm track on a short rendered video: its outputs against their documentation, bad input.
  # One ctest for the suite (like demo): the suite renders and tracks the video once, where a
  # ctest per case would do it once per case (a minute each under ASan).
  adm_video_cli_test(adm_track_tests cli/track_test.cpp)
  add_test(NAME cli.Track COMMAND adm_track_tests)
  set_tests_properties(cli.Track PROPERTIES LABELS cli TIMEOUT 900)

  # adm demo end to end (one run for the suite: a few tens of seconds, longer under ASan).
  add_executable(adm_demo_tests demo/demo_test.cpp)
  target_link_libraries(adm_demo_tests PRIVATE adm::io adm::render GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(adm_demo_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(adm_demo_tests PRIVATE ADM_CLI="$<TARGET_FILE:adm>")
  adm_target_defaults(adm_demo_tests)
  add_dependencies(adm_demo_tests adm)
  add_test(NAME demo COMMAND adm_demo_tests)
  set_tests_properties(demo PROPERTIES LABELS demo TIMEOUT 900)

  # Writes under faults: injected write/fsync failures, kill -9 of refine, demo and track.
  add_executable(adm_fault_tests cli/faults_test.cpp)
  target_link_libraries(adm_fault_tests PRIVATE adm::io adm::render adm::video GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(adm_fault_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(adm_fault_tests PRIVATE ADM_CLI="$<TARGET_FILE:adm>"
                             ADM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
  adm_target_defaults(adm_fault_tests)
  if(ADM_SANITIZE)
    # The kill trials test what a SIGKILL leaves on disk: 20 per command in the release build, 4
    # under the sanitizers (where the 20 would take 8 of the test command's minutes).
    target_compile_definitions(adm_fault_tests PRIVATE ADM_KILL_TRIALS=4)
  endif()
  add_dependencies(adm_fault_tests adm)
  gtest_discover_tests(adm_fault_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS faults TIMEOUT 900)

  # adm serve's logic, without HTTP.
  add_executable(adm_serve_tests cli/serve_test.cpp)
  target_link_libraries(adm_serve_tests PRIVATE adm_serve adm::io GTest::gtest_main)
  target_compile_definitions(adm_serve_tests PRIVATE ADM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples"
                             ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  adm_target_defaults(adm_serve_tests)
  gtest_discover_tests(adm_serve_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cli)

  # The viewer in headless Chromium and its HTTP API, run by node's test runner with
  # playwright-core from web/node_modules (scripts/setup installs node, npm and them). Missing
  # pieces fail the tests with a message saying so; they are never skipped.
  find_program(ADM_NODE node)
  if(NOT ADM_NODE)
    message(FATAL_ERROR "node not found: the browser tests need it (run scripts/setup)")
  endif()
  foreach(name viewer api fit webcam view)
    add_test(NAME browser.${name}
      COMMAND ${ADM_NODE} --test --test-reporter=spec ${CMAKE_CURRENT_SOURCE_DIR}/browser/${name}.test.mjs)
    set_tests_properties(browser.${name} PROPERTIES LABELS browser TIMEOUT 120
      ENVIRONMENT "ADM_CLI=$<TARGET_FILE:adm>;ADM_WEB_DIR=${PROJECT_SOURCE_DIR}/web;ADM_DATA_DIR=${PROJECT_SOURCE_DIR}/data;ADM_TEST_OUTPUT=${CMAKE_CURRENT_BINARY_DIR}/browser")
  endforeach()
  # The webcam mode runs the page's detector on a fake camera for up to a minute.
  set_tests_properties(browser.webcam PROPERTIES TIMEOUT 300)
  # The view test zooms in and out re-adapting the face for each camera (and at a budget).
  set_tests_properties(browser.view PROPERTIES TIMEOUT 180)

  # adm serve under load and against slow and rude clients (tests/load/, docs/reliability.md).
  # The load test's short run (10 s; `node tests/load/load.mjs --seconds 60` is the long one)
  # in the plain builds only: under ASan its RSS criterion would measure ASan's quarantine.
  set(load_env "ADM_CLI=$<TARGET_FILE:adm>;ADM_WEB_DIR=${PROJECT_SOURCE_DIR}/web;ADM_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
  add_test(NAME load.robustness
    COMMAND ${ADM_NODE} --test --test-reporter=spec ${CMAKE_CURRENT_SOURCE_DIR}/load/robustness.test.mjs)
  set_tests_properties(load.robustness PROPERTIES LABELS load TIMEOUT 240 ENVIRONMENT "${load_env}")
  if(NOT ADM_SANITIZE)
    add_test(NAME load.short COMMAND ${ADM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/load/load.mjs --seconds 10 --warmup 5
             --json ${CMAKE_CURRENT_BINARY_DIR}/load-short.json)
    set_tests_properties(load.short PROPERTIES LABELS load TIMEOUT 180 RUN_SERIAL TRUE ENVIRONMENT "${load_env}")
  endif()
endif()

# find_package(adm) from an installed tree: install, configure and build a tiny consumer, run it.
set(consumer_prefix ${CMAKE_BINARY_DIR}/consumer/prefix)
set(consumer_build ${CMAKE_BINARY_DIR}/consumer/build)
add_test(NAME consumer.install
  COMMAND ${CMAKE_COMMAND} --install ${CMAKE_BINARY_DIR} --prefix ${consumer_prefix})
add_test(NAME consumer.configure
  COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR}/consumer -B ${consumer_build} -G ${CMAKE_GENERATOR}
          -DCMAKE_PREFIX_PATH=${consumer_prefix} -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}
          -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER})
add_test(NAME consumer.build COMMAND ${CMAKE_COMMAND} --build ${consumer_build})
add_test(NAME consumer.run
  COMMAND ${consumer_build}/adm_consumer ${PROJECT_SOURCE_DIR}/data/face/canonical_face_468.obj)
set_tests_properties(consumer.install PROPERTIES FIXTURES_SETUP consumer_installed LABELS consumer)
set_tests_properties(consumer.configure PROPERTIES FIXTURES_REQUIRED consumer_installed
  FIXTURES_SETUP consumer_configured LABELS consumer)
set_tests_properties(consumer.build PROPERTIES FIXTURES_REQUIRED consumer_configured
  FIXTURES_SETUP consumer_built LABELS consumer)
set_tests_properties(consumer.run PROPERTIES FIXTURES_REQUIRED consumer_built LABELS consumer
  ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp"
  PASS_REGULAR_EXPRESSION "468 vertices, 898 faces, rendered 16 x 16")

# The Python module's pytest suite (tests/python/, docs/python.md), run with the interpreter the
# module is built for (Debian's /usr/bin/python3) from the build tree's package directory. One
# ctest entry per file, so ctest -j2 spreads them; python.gil measures threads running in
# parallel, so it runs alone (RUN_SERIAL) and with one OpenMP thread per adaptation.
if(ADM_BUILD_PYTHON AND TARGET adm)
  set(python_test_env "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "ADM_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      "ADM_CLI=$<TARGET_FILE:adm>" "MPLBACKEND=Agg" "PYTHONDONTWRITEBYTECODE=1")
  foreach(name mesh model adaptive vision dask examples gil)
    add_test(NAME python.${name}
      COMMAND ${ADM_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${name}.py
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(python.${name} PROPERTIES LABELS python TIMEOUT 300 ENVIRONMENT "${python_test_env}")
  endforeach()
  set_tests_properties(python.gil PROPERTIES RUN_SERIAL TRUE
    ENVIRONMENT "${python_test_env};OMP_NUM_THREADS=1")
endif()

# adm::adapt's view-dependent criterion, the fixed budget and the combination (issue 17): a
# separate binary so it builds without the whole unit suite.
add_executable(adm_view_tests adapt/view_test.cpp)
target_link_libraries(adm_view_tests PRIVATE adm_test_support adm::adapt GTest::gtest_main)
adm_target_defaults(adm_view_tests)
gtest_discover_tests(adm_view_tests TEST_PREFIX view. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# adm::adapt's texture-driven criterion (issue 17): the gradient-energy pyramid and its queries
# against brute-force sums, the criterion's guarantees, and the face's own texture (read with
# adm::render, on adm::face's base mesh).
add_executable(adm_texture_tests adapt/texture_test.cpp)
target_link_libraries(adm_texture_tests PRIVATE adm_test_support adm::adapt adm::face adm::render GTest::gtest_main)
target_compile_definitions(adm_texture_tests PRIVATE ADM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
adm_target_defaults(adm_texture_tests)
gtest_discover_tests(adm_texture_tests TEST_PREFIX texture. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
