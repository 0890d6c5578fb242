# The ViSP anchor of docs/poses.md: an experiment, not part of vsrun's build or CI (needs ViSP >= 3.5).
cmake_minimum_required(VERSION 3.10)
project(visp_anchor CXX)
find_package(VISP REQUIRED visp_core visp_robot visp_visual_features visp_vs)
add_executable(visp_anchor visp_anchor.cpp)
target_include_directories(visp_anchor PRIVATE ${VISP_INCLUDE_DIRS})
target_link_libraries(visp_anchor ${VISP_LIBRARIES})
