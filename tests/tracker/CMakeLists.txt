cor_add_test(test_tracker_units SOURCES test_frame_source.cpp test_detect.cpp test_ballistic.cpp test_synth.cpp
             LIBS tracker)
cor_add_test(test_tracker_truth SOURCES test_ground_truth.cpp LIBS tracker)
cor_add_test(test_tracker_cli SOURCES test_cli.cpp LIBS tracker)
