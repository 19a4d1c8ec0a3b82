cor_add_test(test_tracker_units SOURCES test_frame_source.cpp test_detect.cpp test_ballistic.cpp test_synth.cpp
             LIBS tracker)
cor_add_test(test_tracker_truth SOURCES test_ground_truth.cpp LIBS tracker)
cor_add_test(test_tracker_cli SOURCES test_cli.cpp LIBS tracker)
# Camera files and video (Photron MRAW, VideoCapture, multi-page TIFF), when present.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_sources.cpp)
  cor_add_test(test_tracker_sources SOURCES test_sources.cpp LIBS tracker)
endif()
cor_add_test(test_tracker_batch SOURCES test_batch.cpp LIBS tracker)
