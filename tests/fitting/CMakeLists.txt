cor_add_test(test_fitting_law SOURCES test_law.cpp test_table.cpp LIBS fitting)
