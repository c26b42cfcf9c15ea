cmake_minimum_required(VERSION 3.25)
project(adm VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Adaptive deformable models: deformation fields over (u,v) and a dynamic 4-8 mesh")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(ADM_BUILD_TESTS "Build adm's tests" ${PROJECT_IS_TOP_LEVEL})
option(ADM_BUILD_APPS "Build the adm command-line tool" ${PROJECT_IS_TOP_LEVEL})
option(ADM_BUILD_BENCHMARKS "Build adm-bench with the OpenMesh and CGAL baselines" OFF)
option(ADM_WARNINGS_AS_ERRORS "Treat warnings in adm's own code as errors" ${PROJECT_IS_TOP_LEVEL})
option(ADM_INTERNAL_CHECKS "Enable internal assertions (ADM_ASSERT)" OFF)
option(ADM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The Python module (python/, docs/python.md): on in the release preset. Never with ADM_SANITIZE:
# a sanitized extension module does not load into an ordinary interpreter.
option(ADM_BUILD_PYTHON "Build the Python module adm (pybind11, NumPy) into <build>/python" OFF)
if(ADM_BUILD_PYTHON AND ADM_SANITIZE)
  message(FATAL_ERROR "ADM_BUILD_PYTHON and ADM_SANITIZE are exclusive: a sanitized extension module "
                      "does not load into an ordinary Python interpreter")
endif()
# The libFuzzer harnesses (tests/fuzz, docs/reliability.md): Clang only; every target is built
# with ASan + UBSan and libFuzzer's coverage, and only the libraries and the harnesses are
# built (no CLI, tests, examples or benchmarks), so the fuzz preset stays quick to build.
option(ADM_FUZZ "Build only the libraries and the libFuzzer harnesses (Clang; ASan + UBSan)" OFF)
if(ADM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "ADM_FUZZ needs Clang (libFuzzer): use the fuzz preset (clang-16)")
  endif()
  set(ADM_BUILD_TESTS OFF CACHE BOOL "" FORCE)
  set(ADM_BUILD_APPS OFF CACHE BOOL "" FORCE)
  set(ADM_BUILD_BENCHMARKS OFF CACHE BOOL "" FORCE)
endif()

# Under the sanitizers Eigen switches its heap from malloc to a hand-made aligned allocator
# (it does not trust ASan's malloc to align to 16 bytes), while Ceres, linked from Debian's
# libceres.a and built without them, keeps malloc. Eigen's allocation functions are inline:
# where a call is not inlined the linker keeps one copy for the whole program, so a matrix
# allocated by one scheme could be freed by the other (found when the sanitizer build went to
# -O1: a heap-buffer-overflow in Eigen's free under grid_pca). Both on malloc, then: glibc's
# and ASan's malloc align to 16 bytes on x86-64, all that Eigen's SSE2 code needs.
if(ADM_SANITIZE OR ADM_FUZZ)
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

if(PROJECT_IS_TOP_LEVEL)
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
  set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(AdmModule)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)  # CGAL: adm::face (private), tests and benchmarks
find_package(Boost 1.74 REQUIRED)  # Boost.Graph matchings (header-only), used privately
find_package(OpenEXR 3.1 CONFIG REQUIRED)  # grid fields on disk (adm::io, private)
find_package(PNG 1.6 REQUIRED)              # 16-bit PNG views of grid fields (adm::io, private), adm::render's images
find_package(JPEG REQUIRED)                 # JPEG photos for the landmark detector (adm::render, private; libjpeg-turbo)
find_package(PkgConfig REQUIRED)
# Mesa's offscreen software OpenGL (adm::render, private). admConfig.cmake makes the same target.
pkg_check_modules(OSMesa REQUIRED IMPORTED_TARGET osmesa)
# tinyobjloader is used header-only, compiled in double precision (src/io/tinyobj_impl.cpp).
find_path(ADM_TINYOBJ_INCLUDE_DIR tiny_obj_loader.h REQUIRED)
# tinygltf is used header-only, without stb (src/io/tinygltf.h, src/io/tinygltf_impl.cpp); it
# includes <nlohmann/json.hpp>. Private to adm_io: no target of it is exported.
find_path(ADM_TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_package(OpenMP REQUIRED)  # parallel loops in adm::field (sampling, sampled evaluation)

# ---- modules, strictly downward -------------------------------------------------------
adm_add_module(core
  SOURCES src/core/error.cpp
  PUBLIC_DEPS Eigen3::Eigen)
adm_add_module(mesh
  SOURCES src/mesh/mesh.cpp src/mesh/attributes.cpp src/mesh/build.cpp src/mesh/validate.cpp
  PUBLIC_DEPS adm::core)
adm_add_module(hierarchy
  SOURCES src/hierarchy/hierarchy.cpp src/hierarchy/rbmt.cpp src/hierarchy/adaptive_mesh.cpp
  PUBLIC_DEPS adm::mesh
  PRIVATE_DEPS $<BUILD_INTERFACE:Boost::headers>)
adm_add_module(field
  SOURCES src/field/vector_field.cpp src/field/grid_field.cpp src/field/mesh_field.cpp src/field/falloff_field.cpp
          src/field/model.cpp
          src/field/sampled_model.cpp src/field/pca.cpp
  PUBLIC_DEPS adm::core
  PRIVATE_DEPS OpenMP::OpenMP_CXX)
# No fused multiply-adds: each point's arithmetic is the same in the vectorised and the
# scalar code paths of SampledModel whatever -march a user adds.
target_compile_options(adm_field PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
# SampledModel's combination loops start on a 64-byte boundary, so that their speed does not
# depend on where unrelated code moves them: a loop of about 110 bytes that starts late in a
# 64-byte window spans three of the CPU's fetch windows instead of two, and ran EvalLinear
# 13 % slower on this machine's AMD EPYC when only the code before it had changed.
set_source_files_properties(src/field/sampled_model.cpp PROPERTIES COMPILE_OPTIONS $<$<CXX_COMPILER_ID:GNU,Clang>:-falign-loops=64>)
adm_add_module(adapt
  SOURCES src/adapt/deformable_surface.cpp src/adapt/criteria.cpp src/adapt/view_camera.cpp src/adapt/view_criterion.cpp
          src/adapt/texture_criterion.cpp
  PUBLIC_DEPS adm::hierarchy adm::field
  PRIVATE_DEPS OpenMP::OpenMP_CXX)  # the contour criterion's re-evaluation
# The contour criterion's errors are computed by a vectorised loop, with GCC in AVX2 and
# default clones that give the same bits: no fused multiply-adds, and a square root that sets
# no errno (so that it vectorises; nothing reads errno).
target_compile_options(adm_adapt PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
set_source_files_properties(src/adapt/criteria.cpp PROPERTIES COMPILE_OPTIONS $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>)
adm_add_module(io
  SOURCES src/io/obj.cpp src/io/ply.cpp src/io/mesh_io.cpp src/io/atomic_file.cpp src/io/tinyobj_impl.cpp
          src/io/svg.cpp src/io/field_io.cpp src/io/model_io.cpp src/io/gltf.cpp src/io/tinygltf_impl.cpp
  PUBLIC_DEPS adm::mesh adm::field
  PRIVATE_DEPS OpenEXR::OpenEXR PNG::PNG $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_compile_definitions(adm_io PRIVATE TINYOBJLOADER_USE_DOUBLE)
target_include_directories(adm_io SYSTEM PRIVATE ${ADM_TINYOBJ_INCLUDE_DIR} ${ADM_TINYGLTF_INCLUDE_DIR})
adm_add_module(render
  SOURCES src/render/image.cpp src/render/render.cpp src/render/rasterize.cpp
  PUBLIC_DEPS adm::core
  PRIVATE_DEPS adm::io PkgConfig::OSMesa PNG::PNG JPEG::JPEG)
# The face case study. It reads its data through adm::io and triangulates its base mesh with
# CGAL's constrained Delaunay triangulation (private: CGAL stays out of every header).
find_package(CGAL REQUIRED)
adm_add_module(face
  SOURCES src/face/face_data.cpp src/face/base_mesh.cpp src/face/face_model.cpp src/face/face_surface.cpp
  PUBLIC_DEPS adm::adapt adm::field adm::hierarchy
  PRIVATE_DEPS adm::io CGAL::CGAL $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_compile_definitions(adm_face PRIVATE ADM_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
# Fitting the model to landmarks and the landmark detector's bridge (face + field, never the
# hierarchy). Ceres is private: its headers stay out of adm's.
find_package(Ceres 2.1 REQUIRED)
adm_add_module(vision
  SOURCES src/vision/camera.cpp src/vision/landmarks.cpp src/vision/fit.cpp src/vision/fit_io.cpp src/vision/camera_io.cpp src/vision/synthetic.cpp
          src/vision/filter.cpp src/vision/tracker.cpp src/vision/appearance.cpp
          src/vision/detector.cpp
  PUBLIC_DEPS adm::face adm::field
  PRIVATE_DEPS adm::io Ceres::ceres $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
# The landmark detector's last fallback: the build tree's copy (apps/adm/CMakeLists.txt).
set_property(SOURCE src/vision/detector.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  ADM_DETECTOR_BUILD_DIR="${PROJECT_BINARY_DIR}/share/adm/detector")

# Video files in and out (adm::video): FFmpeg's libraries, private (its headers stay out of adm's).
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavutil)
# Also the face rendered along parameter paths (adm animate) and the path format.
adm_add_module(video
  SOURCES src/video/video.cpp src/video/face_render.cpp src/video/animation.cpp
  PUBLIC_DEPS adm::render adm::vision adm::face adm::field
  PRIVATE_DEPS adm::io PkgConfig::LIBAV $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)

if(ADM_BUILD_APPS OR ADM_FUZZ)
  add_subdirectory(apps/adm)  # only the adm_serve library with ADM_FUZZ
endif()
if(ADM_BUILD_APPS)
  add_subdirectory(examples)
endif()

if(ADM_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(ADM_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()

if(ADM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(ADM_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

# ---- install and package config ------------------------------------------------------
include(CMakePackageConfigHelpers)
install(DIRECTORY include/adm TYPE INCLUDE)
install(EXPORT admTargets NAMESPACE adm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/adm)
configure_package_config_file(cmake/admConfig.cmake.in ${PROJECT_BINARY_DIR}/admConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/adm)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/admConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/admConfig.cmake ${PROJECT_BINARY_DIR}/admConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/adm)
