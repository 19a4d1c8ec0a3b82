# Shared plumbing every module may use: CSV, atomic file writes, JSON, plots, progress, errors.
add_library(cor_common
  src/csv.cpp
  src/files.cpp
  src/plot.cpp
  src/progress.cpp
  src/strings.cpp)
target_include_directories(cor_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cor_common PUBLIC opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
target_compile_definitions(cor_common PUBLIC COR_VERSION="${PROJECT_VERSION}")
