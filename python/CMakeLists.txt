# The Python module `adm` (docs/python.md): a package directory <build>/python/adm/ with the
# pybind11 extension adm/_adm*.so, the pure-Python modules, the .pyi stubs and py.typed, so that
#   PYTHONPATH=<build>/python /usr/bin/python3 -c "import adm"
# works from the build tree; `cmake --install` copies the same directory into the interpreter's
# site-packages (ADM_PYTHON_INSTALL_DIR, relative to the install prefix).
#
# The interpreter is Debian's /usr/bin/python3 (its python3-numpy, python3-pybind11): a pyenv or
# virtualenv python3 earlier on the PATH is not the one the module is for. The release preset sets
# Python_EXECUTABLE=/usr/bin/python3; give another with -DPython_EXECUTABLE=... .
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter the module is built for")
endif()
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
# pybind11 finds the Python above (FindPython mode). Its headers and Python's come from imported
# targets, so they are SYSTEM includes: -Werror applies to adm's code only.
find_package(pybind11 2.10 CONFIG REQUIRED)

execute_process(COMMAND ${Python_EXECUTABLE} -c "import numpy; print(numpy.__version__)"
  OUTPUT_VARIABLE adm_numpy_version OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE adm_numpy_missing)
if(adm_numpy_missing)
  message(FATAL_ERROR "${Python_EXECUTABLE} has no numpy: run scripts/setup (python3-numpy)")
endif()
# The interpreter, for the tests (tests/CMakeLists.txt) and the benchmark scripts.
set(ADM_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "The Python interpreter of the adm module")
message(STATUS "adm Python module for ${Python_EXECUTABLE} (Python ${Python_VERSION}, NumPy ${adm_numpy_version})")

# Where `cmake --install` puts the package, relative to the prefix: the interpreter's own
# platlib scheme (on Debian lib/python3.11/dist-packages, which both /usr and /usr/local serve).
if(NOT DEFINED ADM_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python_EXECUTABLE} -c
    "import sysconfig; p = sysconfig.get_path('platlib', vars={'platbase': '@', 'base': '@'}); print(p.replace('@/local/', '').replace('@/', ''))"
    OUTPUT_VARIABLE adm_python_platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(ADM_PYTHON_INSTALL_DIR ${adm_python_platlib} CACHE STRING
    "Install directory of the Python package adm, relative to CMAKE_INSTALL_PREFIX")
endif()

set(package_dir ${PROJECT_BINARY_DIR}/python/adm)

pybind11_add_module(adm_python MODULE NO_EXTRAS
  src/module.cpp src/convert.cpp src/mesh.cpp src/model.cpp src/vision.cpp)
set_target_properties(adm_python PROPERTIES OUTPUT_NAME _adm
  LIBRARY_OUTPUT_DIRECTORY ${package_dir}
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(adm_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(adm_python PRIVATE adm::vision adm::face adm::adapt adm::io adm::render adm::hierarchy adm::mesh)
adm_target_defaults(adm_python)

# The pure-Python part, the stubs and the PEP 561 marker, copied beside the extension.
set(python_files __init__.py face.py vision.py py.typed __init__.pyi _adm.pyi face.pyi vision.pyi)
set(python_outputs "")
foreach(f IN LISTS python_files)
  add_custom_command(OUTPUT ${package_dir}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/adm/${f} ${package_dir}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/adm/${f} COMMENT "python/adm/${f}" VERBATIM)
  list(APPEND python_outputs ${package_dir}/${f})
endforeach()
add_custom_target(adm_python_files ALL DEPENDS ${python_outputs})
add_dependencies(adm_python adm_python_files)
if(TARGET adm_share)
  add_dependencies(adm_python adm_share)  # the detector's files, for adm.vision.detect
endif()

install(TARGETS adm_python LIBRARY DESTINATION ${ADM_PYTHON_INSTALL_DIR}/adm)
install(FILES ${python_outputs} DESTINATION ${ADM_PYTHON_INSTALL_DIR}/adm)
