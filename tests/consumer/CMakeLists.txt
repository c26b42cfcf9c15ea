# A project outside adm's tree that uses an installed adm through find_package.
cmake_minimum_required(VERSION 3.25)
project(adm_consumer LANGUAGES CXX)
find_package(adm 0.1 REQUIRED)
add_executable(adm_consumer main.cpp)
target_link_libraries(adm_consumer PRIVATE adm::io adm::mesh adm::render)
