cor_add_test(test_common SOURCES test_common.cpp LIBS cor_common opencv_imgcodecs)
