find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
# cpp-httplib 0.11 as Debian builds it: a shared library whose header must see the same
# feature macros (OpenSSL, zlib, brotli), which its pkg-config file gives. The header lives in
# /usr/include, a system directory, so its own warnings are not ours.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib>=0.11)

# The viewer's logic (server.h), a library so tests can link it.
add_library(adm_serve STATIC server.cpp)
target_include_directories(adm_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adm_serve PUBLIC adm::adapt adm::vision nlohmann_json::nlohmann_json PRIVATE PkgConfig::HTTPLIB)
adm_target_defaults(adm_serve)
if(NOT ADM_BUILD_APPS)  # ADM_FUZZ: the fuzz harness of the API needs only adm_serve
  return()
endif()

add_executable(adm main.cpp cmd_info.cpp cmd_split.cpp cmd_svg.cpp cmd_rbmt.cpp cmd_refine.cpp cmd_serve.cpp cmd_demo.cpp
  cmd_detect.cpp cmd_fit.cpp cmd_animate.cpp cmd_track.cpp vision_common.cpp)
target_link_libraries(adm PRIVATE adm_serve adm::video adm::vision adm::face adm::render adm::io adm::adapt adm::hierarchy adm::mesh CLI11::CLI11
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)  # OpenMP: adm track --threads
target_compile_definitions(adm PRIVATE ADM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
adm_target_defaults(adm)
install(TARGETS adm RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# ---- share/adm: the viewer's static files, the example model and the face data ------------------------
# Copied into <build>/share/adm at build time, the layout of an installed <prefix>/share/adm,
# so `adm serve` finds them next to its executable in both. three.js comes from web/node_modules
# (npm ci in web/, which scripts/setup runs): never from a CDN.
set(share_dir ${PROJECT_BINARY_DIR}/share/adm)
set(web_src ${PROJECT_SOURCE_DIR}/web)
set(three_build ${web_src}/node_modules/three/build)
# Appends the "FROM|TO" entries of the list named `entries` to share_files when every FROM
# exists; otherwise warns with `message` and the missing files (the npm packages of web/).
function(share_if_present entries message)
  set(missing "")
  foreach(entry IN LISTS ${entries})
    string(REPLACE "|" ";" pair "${entry}")
    list(GET pair 0 from)
    if(NOT EXISTS ${from})
      list(APPEND missing ${from})
    endif()
  endforeach()
  if(missing)
    message(WARNING "${message}; missing: ${missing}")
  else()
    set(share_files ${share_files} ${${entries}} PARENT_SCOPE)
  endif()
endfunction()
set(share_files
  "${web_src}/index.html|web/index.html"
  "${web_src}/app.js|web/app.js"
  "${PROJECT_SOURCE_DIR}/examples/models/bumps.json|models/bumps.json"
  "${PROJECT_SOURCE_DIR}/examples/models/bumps.field0.exr|models/bumps.field0.exr")
# The face data that adm serve and adm demo read, with its notice and licenses.
foreach(f canonical_face_468.obj individual_astronaut_468.obj individual_hopper_468.obj mesh_annotations.json
          texture_astronaut.png texture_hopper.png NOTICE.md LICENSE-Apache-2.0 LICENSE-MIT-human
          LICENSE-MIT-clmtrackr)
  list(APPEND share_files "${PROJECT_SOURCE_DIR}/data/face/${f}|face/${f}")
endforeach()
# The ground-truth parameter paths of the tracking measurements (adm animate, docs/vision.md).
foreach(f tracking.json tracking-leave.json)
  list(APPEND share_files "${PROJECT_SOURCE_DIR}/data/paths/${f}|paths/${f}")
endforeach()
# The two portraits (adm detect, adm fit, the tests).
foreach(f astronaut.png grace_hopper.jpg)
  list(APPEND share_files "${PROJECT_SOURCE_DIR}/data/face/photos/${f}|face/photos/${f}")
endforeach()
# The landmark detector (adm::vision::Detector, web/detector/NOTICE.md): its worker, the
# @vladmandic/human models, and the TensorFlow.js files Node needs, in a node_modules of their
# own so Node's resolution finds them in the build tree and in an installed tree alike.
set(npm_dir ${web_src}/node_modules)
set(human_dir ${npm_dir}/@vladmandic/human)
list(APPEND share_files
  "${web_src}/detector/detect.mjs|detector/detect.mjs"
  "${web_src}/detector/facemesh.js|detector/facemesh.js"
  "${web_src}/detector/NOTICE.md|detector/NOTICE.md"
  "${web_src}/detector/package.json|detector/package.json"
  "${PROJECT_SOURCE_DIR}/data/face/LICENSE-Apache-2.0|detector/LICENSE-Apache-2.0")
set(detector_npm_files
  "${human_dir}/models/blazeface.json|detector/models/blazeface.json"
  "${human_dir}/models/blazeface.bin|detector/models/blazeface.bin"
  "${human_dir}/models/facemesh.json|detector/models/facemesh.json"
  "${human_dir}/models/facemesh.bin|detector/models/facemesh.bin"
  "${human_dir}/LICENSE|detector/LICENSE-MIT-human")
foreach(p tfjs-core/dist/tf-core.node.js tfjs-converter/dist/tf-converter.node.js
          tfjs-backend-wasm/dist/tf-backend-wasm.node.js tfjs-backend-wasm/dist/tfjs-backend-wasm-simd.wasm
          tfjs-backend-wasm/dist/tfjs-backend-wasm.wasm
          tfjs-core/package.json tfjs-converter/package.json tfjs-backend-wasm/package.json)
  list(APPEND detector_npm_files "${npm_dir}/@tensorflow/${p}|detector/node_modules/@tensorflow/${p}")
endforeach()
share_if_present(detector_npm_files "the landmark detector's npm files are missing (run scripts/setup, or `npm ci` in web/): adm detect and the detector tests will fail")
if(EXISTS ${three_build}/three.module.js)
  list(APPEND share_files
    "${three_build}/three.module.js|web/three.module.js"
    "${three_build}/three.core.js|web/three.core.js"
    "${web_src}/node_modules/three/LICENSE|web/three.LICENSE.txt")
else()
  message(WARNING "web/node_modules/three is missing (run scripts/setup, or `npm ci` in web/): "
                  "the viewer will have no three.js and the browser tests will fail")
endif()
# The viewer's "Fit a photo" panel and webcam mode (docs/viewer.md): their scripts, the detector's pipeline and
# models, and TensorFlow.js's browser bundles with the wasm backend's binaries, all under the web
# root (web/detector/, web/tfjs/), from web/ and web/node_modules: never from a CDN.
list(APPEND share_files "${web_src}/fit.js|web/fit.js" "${web_src}/webcam.js|web/webcam.js"
  "${web_src}/detector/facemesh.js|web/detector/facemesh.js")
set(viewer_fit_npm_files
  "${web_src}/node_modules/@vladmandic/human/models/blazeface.json|web/detector/models/blazeface.json"
  "${web_src}/node_modules/@vladmandic/human/models/blazeface.bin|web/detector/models/blazeface.bin"
  "${web_src}/node_modules/@vladmandic/human/models/facemesh.json|web/detector/models/facemesh.json"
  "${web_src}/node_modules/@vladmandic/human/models/facemesh.bin|web/detector/models/facemesh.bin"
  "${web_src}/node_modules/@vladmandic/human/LICENSE|web/detector/models/LICENSE-MIT-human.txt"
  "${web_src}/node_modules/@tensorflow/tfjs-core/dist/tf-core.min.js|web/tfjs/tf-core.min.js"
  "${web_src}/node_modules/@tensorflow/tfjs-converter/dist/tf-converter.min.js|web/tfjs/tf-converter.min.js"
  "${web_src}/node_modules/@tensorflow/tfjs-backend-wasm/dist/tf-backend-wasm.min.js|web/tfjs/tf-backend-wasm.min.js"
  "${web_src}/node_modules/@tensorflow/tfjs-backend-wasm/dist/tfjs-backend-wasm.wasm|web/tfjs/tfjs-backend-wasm.wasm"
  "${web_src}/node_modules/@tensorflow/tfjs-backend-wasm/dist/tfjs-backend-wasm-simd.wasm|web/tfjs/tfjs-backend-wasm-simd.wasm"
  "${PROJECT_SOURCE_DIR}/data/face/LICENSE-Apache-2.0|web/tfjs/LICENSE-Apache-2.0.txt")
share_if_present(viewer_fit_npm_files "the viewer's photo fit needs npm files that are missing (run scripts/setup, or `npm ci` in web/)")
set(share_outputs "")
foreach(entry IN LISTS share_files)
  string(REPLACE "|" ";" pair "${entry}")
  list(GET pair 0 from)
  list(GET pair 1 to)
  add_custom_command(OUTPUT ${share_dir}/${to}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${from} ${share_dir}/${to}
    DEPENDS ${from} COMMENT "share/adm/${to}" VERBATIM)
  list(APPEND share_outputs ${share_dir}/${to})
  get_filename_component(to_dir ${to} DIRECTORY)
  install(FILES ${share_dir}/${to} DESTINATION ${CMAKE_INSTALL_DATADIR}/adm/${to_dir})
endforeach()
add_custom_target(adm_share ALL DEPENDS ${share_outputs})
add_dependencies(adm adm_share)
