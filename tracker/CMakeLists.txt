# tracker: drop-test frames -> detections -> trajectory -> ballistic fits -> bounces (COR per bounce).
add_library(tracker
  src/frame_source.cpp
  src/synth.cpp
  src/detect.cpp
  src/ballistic.cpp
  src/bounces.cpp
  src/track.cpp
  src/outputs.cpp)
target_include_directories(tracker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tracker PUBLIC cor_common opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
                      Eigen3::Eigen Threads::Threads)
