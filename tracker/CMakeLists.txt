# tracker: drop-test frames -> detections -> trajectory -> ballistic fits -> bounces (COR per bounce).
file(GLOB tracker_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(tracker ${tracker_sources})
target_include_directories(tracker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tracker PUBLIC cor_common opencv_core opencv_imgproc opencv_calib3d
                      Eigen3::Eigen Threads::Threads)
