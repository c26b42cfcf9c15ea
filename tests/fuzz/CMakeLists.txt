# libFuzzer harnesses, one per input adm reads (docs/reliability.md). Built by the fuzz preset
# (clang-16, ASan + UBSan, ADM_FUZZ=ON), which builds nothing else but the libraries they link.
# Each harness is a test twice: over its seed corpus (tests/fuzz/corpus/<target>/, every file
# once, so a fixed crash stays fixed), and a bounded run of ADM_FUZZ_SECONDS from that corpus.
set(ADM_FUZZ_SECONDS 10 CACHE STRING "Seconds of each harness's bounded fuzzing run in ctest")

set(fuzz_targets obj ply exr png jpeg gltf model landmarks camera serve)
set(fuzz_libs_obj adm::io)
set(fuzz_libs_ply adm::io)
set(fuzz_libs_exr adm::io)
set(fuzz_libs_png adm::render)
set(fuzz_libs_jpeg adm::render)
set(fuzz_libs_gltf adm::io)
set(fuzz_libs_model adm::io)
set(fuzz_libs_landmarks adm::vision)
set(fuzz_libs_camera adm::vision)
set(fuzz_libs_serve adm_serve adm::io)

set(corpus_root ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set(dict_root ${CMAKE_CURRENT_SOURCE_DIR}/dict)
foreach(t IN LISTS fuzz_targets)
  if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${t}.cpp)
    continue()
  endif()
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE ${fuzz_libs_${t}})
  target_include_directories(fuzz_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  adm_target_defaults(fuzz_${t})
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  set(dict_arg "")
  if(EXISTS ${dict_root}/${t}.dict)
    set(dict_arg -dict=${dict_root}/${t}.dict)
  endif()
  # Every corpus file once (a regression test of every crash fixed).
  add_test(NAME fuzz.${t}.corpus COMMAND fuzz_${t} -runs=0 -rss_limit_mb=2048 -timeout=25 ${corpus_root}/${t})
  # A bounded run from the corpus; new inputs go to a scratch corpus in the build tree.
  set(work ${CMAKE_CURRENT_BINARY_DIR}/work/${t})
  add_test(NAME fuzz.${t}.run
    COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
            $<TARGET_FILE:fuzz_${t}> -max_total_time=${ADM_FUZZ_SECONDS} -rss_limit_mb=2048 -timeout=25
            -max_len=65536 -print_final_stats=1 ${dict_arg} -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/crash-${t}-
            ${work} ${corpus_root}/${t})
  set_tests_properties(fuzz.${t}.corpus PROPERTIES LABELS fuzz TIMEOUT 300)
  set_tests_properties(fuzz.${t}.run PROPERTIES LABELS fuzz TIMEOUT 120)
  file(MAKE_DIRECTORY ${work})
endforeach()
target_compile_definitions(fuzz_serve PRIVATE ADM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")

# Writes the generated seeds (run by hand once; the corpora are committed).
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE adm::io adm::render adm::vision PNG::PNG JPEG::JPEG)
adm_target_defaults(fuzz_make_seeds)
