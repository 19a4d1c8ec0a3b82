# Shared plumbing every module may use: CSV, atomic file writes, JSON, HDF5, plots, progress, errors.
# FindHDF5 probes its C wrapper with a C compile, so the C language must be on.
enable_language(C)
find_package(HDF5 REQUIRED COMPONENTS C)
add_library(cor_common
  src/csv.cpp
  src/files.cpp
  src/hdf5.cpp
  src/plot.cpp
  src/progress.cpp
  src/strings.cpp)
target_include_directories(cor_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(cor_common PUBLIC opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
                      ${HDF5_C_LIBRARIES})
target_compile_definitions(cor_common PUBLIC COR_VERSION="${PROJECT_VERSION}" ${HDF5_C_DEFINITIONS})
