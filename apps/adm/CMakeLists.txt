find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
# cpp-httplib 0.11 as Debian builds it: a shared library whose header must see the same
# feature macros (OpenSSL, zlib, brotli), which its pkg-config file gives. The header lives in
# /usr/include, a system directory, so its own warnings are not ours.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib>=0.11)

# The viewer's logic (server.h), a library so tests can link it.
add_library(adm_serve STATIC server.cpp)
target_include_directories(adm_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adm_serve PUBLIC adm::adapt nlohmann_json::nlohmann_json PRIVATE PkgConfig::HTTPLIB)
adm_target_defaults(adm_serve)

add_executable(adm main.cpp cmd_info.cpp cmd_split.cpp cmd_svg.cpp cmd_rbmt.cpp cmd_refine.cpp cmd_serve.cpp cmd_demo.cpp)
target_link_libraries(adm PRIVATE adm_serve adm::face adm::render adm::io adm::adapt adm::hierarchy adm::mesh CLI11::CLI11
  nlohmann_json::nlohmann_json)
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
if(EXISTS ${three_build}/three.module.js)
  list(APPEND share_files
    "${three_build}/three.module.js|web/three.module.js"
    "${three_build}/three.core.js|web/three.core.js"
    "${web_src}/node_modules/three/LICENSE|web/three.LICENSE.txt")
else()
  message(WARNING "web/node_modules/three is missing (run scripts/setup, or `npm ci` in web/): "
                  "the viewer will have no three.js and the browser tests will fail")
endif()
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
