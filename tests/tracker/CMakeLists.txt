cor_add_test(test_tracker_units SOURCES test_frame_source.cpp test_detect.cpp test_ballistic.cpp test_synth.cpp
             LIBS tracker opencv_imgcodecs)
cor_add_test(test_tracker_truth SOURCES test_ground_truth.cpp LIBS tracker)
cor_add_test(test_tracker_realistic SOURCES test_realistic.cpp LIBS tracker)
cor_add_test(test_tracker_cli SOURCES test_cli.cpp LIBS tracker opencv_imgcodecs)
# The tests write images and videos with OpenCV directly (the library reads them through its plugin).
# Camera files and video (Photron MRAW, VideoCapture, multi-page TIFF), when present.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_sources.cpp)
  cor_add_test(test_tracker_sources SOURCES test_sources.cpp LIBS tracker opencv_imgcodecs opencv_videoio)
endif()
cor_add_test(test_tracker_batch SOURCES test_batch.cpp LIBS tracker)
# Real recordings from ../shared (skipped when absent, failing under CI=true).
cor_add_test(test_tracker_real SOURCES test_real_footage.cpp LIBS tracker opencv_videoio)
# test_detect.cpp and test_sources.cpp check the tracker's internal pieces (tracker/src: the component
# labelling, masks, camera-file sources), which the public headers do not expose.
target_include_directories(test_tracker_units PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src)
if(TARGET test_tracker_sources)
  target_include_directories(test_tracker_sources PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src)
endif()
# The motion phases on made-up detections (tracker/src/phases.hpp is internal).
cor_add_test(test_tracker_phases SOURCES test_phases.cpp LIBS tracker)
target_include_directories(test_tracker_phases PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src)
# Which way is down: made-up detections (tracker/src/orientation.hpp is internal) and a turned render.
cor_add_test(test_tracker_orientation SOURCES test_orientation.cpp LIBS tracker opencv_imgcodecs)
target_include_directories(test_tracker_orientation PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src)
cor_add_test(test_tracker_lens_estimate SOURCES test_lens_estimate.cpp LIBS tracker)
cor_add_test(test_tracker_view_edges SOURCES test_view_edges.cpp LIBS tracker)
# The video tests check that FFmpeg's direct decoding is used where it is built.
if(TARGET test_tracker_sources AND TARGET cor_video_libav)
  target_compile_definitions(test_tracker_sources PRIVATE COR_EXPECT_LIBAV=1)
endif()
# Failure modes found by bench/tracker/robustness_sweep.py, each on a small render.
cor_add_test(test_tracker_robustness SOURCES test_robustness.cpp LIBS tracker)
